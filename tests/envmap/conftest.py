"""Fixtures for the environment-map tests: the shared PSH Sponza cubemap."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nesp_s2l2.envmap import load_polarsh


@pytest.fixture(scope="session")
def sponza_pattern(shared_dir: Path) -> str:
    folder = shared_dir / "data" / "psh_envmaps"
    if not (folder / "sponza_64_s0.exr").is_file():
        pytest.skip(f"PSH Sponza cubemap not found in {folder}")
    return str(folder / "sponza_64_s%d.exr")


@pytest.fixture(scope="session")
def sponza(sponza_pattern: str) -> np.ndarray:
    return load_polarsh(sponza_pattern)
