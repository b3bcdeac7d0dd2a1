"""Count the code lines of the hand-written config validation (by AST).

Counted: the functions and methods of the config modules (validators, checking functions,
loading and conversion helpers: decorators, signature and body) and any other executable
module-level statement (a call, a loop). Not counted: schema declarations — a class body's
fields ``name: type = default`` and ``model_config``, and module-level assignments (type
aliases, constant tables, the union of a spec's kinds) — imports, docstrings, comments and
blank lines. A code line is a source line holding part of a counted statement. Usage::

    python scripts/count_validation_lines.py [FILE ...]
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path

DEFAULT_FILES = [
    "nesp_s2l2/io/config.py",
    "nesp_s2l2/train/config.py",
    "nesp_s2l2/model/config.py",
    "nesp_s2l2/data/config.py",
    "data_gen/config.py",
    "data_gen/config_specs.py",
]


def _is_docstring(node: ast.stmt) -> bool:
    return isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)


def _is_declaration(node: ast.stmt) -> bool:
    """A schema field (``x: int = 3``) or the schema's ``model_config = ...``."""
    if isinstance(node, ast.AnnAssign):
        return True
    return isinstance(node, ast.Assign) and any(
        isinstance(t, ast.Name) and t.id == "model_config" for t in node.targets
    )


def _counted_lines(body: list[ast.stmt], in_class: bool, source: list[str]) -> set[int]:
    lines: set[int] = set()
    for node in body:
        if _is_docstring(node) or isinstance(node, (ast.Import, ast.ImportFrom)):
            continue
        if (in_class and _is_declaration(node)) or isinstance(node, ast.Assign | ast.AnnAssign):
            continue
        if isinstance(node, ast.ClassDef):  # its body is counted statement by statement
            lines |= _counted_lines(node.body, True, source)
            continue
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            first = min([d.lineno for d in node.decorator_list] + [node.lineno])
            inner = _counted_lines(node.body, False, source)
            header = range(first, node.body[0].lineno)
            lines |= inner | {n for n in header if _is_code(source[n - 1])}
            continue
        lines |= {n for n in range(node.lineno, node.end_lineno + 1) if _is_code(source[n - 1])}
    return lines


def _is_code(line: str) -> bool:
    text = line.strip()
    return bool(text) and not text.startswith("#")


def count(path: Path) -> int:
    """Counted code lines of one module (0 when the file does not exist)."""
    if not path.is_file():
        return 0
    text = path.read_text()
    return len(_counted_lines(ast.parse(text).body, False, text.splitlines()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="*", default=DEFAULT_FILES)
    args = parser.parse_args()
    total = 0
    for name in args.files:
        n = count(Path(name))
        total += n
        print(f"{n:5d}  {name}")
    print(f"{total:5d}  total")


if __name__ == "__main__":
    main()
