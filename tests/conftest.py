"""Shared pytest fixtures.

``repo_root``: the repository root. Test data lives inside the repository under
``tests/assets/`` (each folder with its licence and provenance), so a fresh clone needs
nothing from outside it.

``spectral_tiny``: the ``spectral_tiny`` dataset preset (3 bands), generated once per session by
``nesp-datagen`` with its defaults; the spectral tests read it and never write into it.

``load_script``: ``load_script("fig6c")`` imports ``scripts/fig6c.py`` as a module from its
file (scripts are not a package; nothing is added to ``sys.path``).

Shared test helpers are modules of the ``tests`` package (``tests/__init__.py``), imported by
their full name, e.g. ``from tests.core.core_helpers import unit``.

With ``CI`` set in the environment (as ``.ci/run`` has it), hypothesis runs derandomized.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest
from hypothesis import settings

# CI runs the property tests with a fixed example sequence (reproducible verdicts);
# locally hypothesis keeps exploring new examples on every run.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

REPO_ROOT = Path(__file__).resolve().parents[1]

# the mutation harness (tests/mutation/) is run as a program, not collected: its
# mutation_test.py would match pytest's *_test.py pattern
collect_ignore = ["mutation"]


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def load_script() -> Callable[[str], ModuleType]:
    def load(name: str) -> ModuleType:
        path = REPO_ROOT / "scripts" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(f"scripts_{name}", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load


@pytest.fixture(scope="session")
def spectral_tiny(tmp_path_factory) -> Path:
    """The ``spectral_tiny`` preset generated with the CLI defaults (variant auto), read only."""
    from data_gen.cli import main

    out = tmp_path_factory.mktemp("spectral_tiny") / "st"
    assert main(["--config", "spectral_tiny", "--out", str(out), "--quiet"]) == 0
    return out
