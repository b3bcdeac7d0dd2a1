"""The mutation harness's mutants stay applicable: a refactor that moves a mutated snippet or
a test a mutant names fails here, the moment it lands, instead of deep inside a mutation run.

The second test runs the harness on a small repository of its own, so that it shows the stale
check stops a run before anything runs, whatever the state of the real mutants.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HARNESS = REPO / "tests" / "mutation" / "mutation_test.py"


def _harness(script: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(script), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_every_mutant_applies_and_names_existing_tests():
    run = _harness(HARNESS, "--check", cwd=REPO)
    assert run.returncode == 0, run.stderr
    assert "mutants apply and name existing tests" in run.stdout


MUTANTS_OF_THE_TOY_REPOSITORY = """
import importlib.util
import sys

# the real Edit and Mutant classes, from the repository's tests/mutation/mutants.py
_spec = importlib.util.spec_from_file_location("real_mutants", {real!r})
_real = sys.modules["real_mutants"] = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_real)
Edit, Mutant = _real.Edit, _real.Mutant

MUTANTS = [
    Mutant("applies", "toy", "sign", (Edit("toy/code.py", "a + b", "a - b"),),
           ("tests/test_toy.py::test_add",)),
    Mutant("snippet_moved", "toy", "gone", (Edit("toy/code.py", "a * b", "a / b"),),
           ("tests/test_toy.py",)),
    Mutant("snippet_twice", "toy", "twice", (Edit("toy/code.py", "return", "return -"),),
           ("tests/test_toy.py",)),
    Mutant("test_renamed", "toy", "test", (Edit("toy/code.py", "a + b", "b + a"),),
           ("tests/test_toy.py::test_sum[1-2]",)),
    Mutant("file_moved", "toy", "file", (Edit("toy/old.py", "x", "y"),), ("tests",)),
]
"""


def test_a_stale_mutant_stops_the_run_before_any_test_runs(tmp_path):
    repo = tmp_path / "repo"
    harness = repo / "tests" / "mutation"
    harness.mkdir(parents=True)
    (repo / "toy").mkdir()
    shutil.copy2(HARNESS, harness / "mutation_test.py")
    toy_mutants = MUTANTS_OF_THE_TOY_REPOSITORY.format(real=str(HARNESS.parent / "mutants.py"))
    (harness / "mutants.py").write_text(textwrap.dedent(toy_mutants))
    (repo / "toy" / "code.py").write_text(
        "def add(a, b):\n    return a + b\n\n\ndef one():\n    return 1\n"
    )
    (repo / "tests" / "test_toy.py").write_text("def test_add():\n    assert True\n")
    out = tmp_path / "report"

    for args in ([], ["--check"]):
        run = _harness(harness / "mutation_test.py", *args, "--out", str(out), cwd=repo)
        assert run.returncode == 3, run.stdout + run.stderr
        lines = run.stderr.splitlines()
        assert lines[0].startswith("4 of 5 mutants are stale")
        assert lines[1:] == [
            "  snippet_moved: toy/code.py: snippet found 0 times (expected once): 'a * b'",
            "  snippet_twice: toy/code.py: snippet found 2 times (expected once): 'return'",
            "  test_renamed: tests/test_toy.py: no test function test_sum",
            "  file_moved: toy/old.py: file not found",
        ]
        assert "baseline" not in run.stdout and not out.exists()

    run = _harness(harness / "mutation_test.py", "--check", "--only", "applies", cwd=repo)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "all 1 mutants apply and name existing tests"
