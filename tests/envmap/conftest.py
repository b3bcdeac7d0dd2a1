"""Fixtures for the environment-map tests: the PSH Sponza cubemap vendored in tests/assets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nesp_s2l2.envmap import load_polarsh

#: The PSH Sponza cubemap (BSD-3, provenance in its README.md), one RGB EXR per Stokes component.
SPONZA_DIR = Path(__file__).resolve().parents[1] / "assets" / "psh_envmaps"


@pytest.fixture(scope="session")
def sponza_pattern() -> str:
    return str(SPONZA_DIR / "sponza_64_s%d.exr")


@pytest.fixture(scope="session")
def sponza(sponza_pattern: str) -> np.ndarray:
    return load_polarsh(sponza_pattern)
