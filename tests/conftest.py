"""Shared pytest fixtures.

``shared_dir``: the project's shared folder (``$NESP_SHARED`` if set, else ``<repo>/../shared``),
holding the paper, conventions and the PSH Sponza environment map. Tests that need it skip
with a clear reason when it is absent.

With ``CI`` set in the environment (as ``.ci/run`` has it), hypothesis runs derandomized.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# CI runs the property tests with a fixed example sequence (reproducible verdicts);
# locally hypothesis keeps exploring new examples on every run.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

REPO_ROOT = Path(__file__).resolve().parents[1]


def find_shared_dir() -> Path | None:
    env = os.environ.get("NESP_SHARED")
    candidates = [Path(env)] if env else []
    candidates.append(REPO_ROOT.parent / "shared")
    for c in candidates:
        if c.is_dir():
            return c
    return None


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    d = find_shared_dir()
    if d is None:
        pytest.skip("shared folder not found (set NESP_SHARED or place it at ../shared)")
    return d


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT
