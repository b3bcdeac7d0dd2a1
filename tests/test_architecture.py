"""The package's imports run one way (README "Layout"): math core → io/data/viz →
envmap/fields/render/capture → model → eval → train → experiments → cli; the library never
imports data_gen or Mitsuba. Every import in every module is checked, function-level ones
too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "nesp_s2l2"
LAYER = {
    **dict.fromkeys(
        ("frames", "s2l2", "stokes", "sky", "rotations", "_checks", "mueller", "mueller_table"), 0
    ),
    **dict.fromkeys(("io", "viz", "data"), 1),
    # capture: raw frames → a dataset, with data/'s demosaicing and cameras; eval's pose errors
    # align cameras with its world module, and cli runs it
    **dict.fromkeys(("envmap", "fields", "render", "capture"), 2),
    "model": 3,
    "eval": 4,
    "train": 5,
    "experiments": 6,
    "viewer": 7,  # the live viewer: renders with eval, loads runs with train; cli starts it
    "cli": 7,
}


def _imports(path: Path) -> list[tuple[str, int]]:
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            found.append((node.module, node.lineno))
        elif isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
    return found


MODULES = sorted(
    p for p in PACKAGE.rglob("*.py") if p.relative_to(PACKAGE).parts[0] != "__init__.py"
)


def test_every_top_level_module_has_a_layer():
    names = {p.relative_to(PACKAGE).parts[0].removesuffix(".py") for p in MODULES}
    assert names <= set(LAYER), f"modules without a layer: {sorted(names - set(LAYER))}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_run_one_way(path: Path):
    own = LAYER[path.relative_to(PACKAGE).parts[0].removesuffix(".py")]
    for module, line in _imports(path):
        top = module.split(".")[0]
        assert top not in ("data_gen", "mitsuba", "drjit"), f"{path}:{line} imports {module}"
        if top == "nesp_s2l2" and "." in module:
            target = LAYER[module.split(".")[1]]
            assert target <= own, f"{path}:{line}: layer {own} imports {module} (layer {target})"
