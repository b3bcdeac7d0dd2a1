"""Shared pytest fixtures.

``shared_dir``: the project's shared folder (``$NESP_SHARED`` if set, else ``<repo>/../shared``),
holding the paper, conventions and the PSH Sponza environment map. Tests that need it skip
with a clear reason when it is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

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
