"""Shared pytest fixtures.

``repo_root``: the repository root. Test data lives inside the repository under
``tests/assets/`` (each folder with its licence and provenance), so a fresh clone needs
nothing from outside it.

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


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT
