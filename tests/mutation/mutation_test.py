#!/usr/bin/env python3
"""Mutation testing: do the tests catch real bugs?

Applies each named semantic mutant of ``tests/mutation/mutants.py`` (exact source edits: a
sign, a missing state restore, a frame fed the wrong direction, ...) to a temporary copy of the
repository and runs the tests that should catch it there (``python -m pytest -x`` with
``PYTHONPATH`` = the copy, so the mutated code is what gets imported; ``CI=true``, so property
tests run their fixed example sequence and oracle packages are required). A mutant is

- killed    when its tests fail (pytest exit code 1),
- survived  when they pass: a blind spot of the suite,
- timeout   when they run past ``--timeout`` (counted as killed, listed separately),
- error     when pytest cannot run them (collection error, no tests: fix the mutant).

Before anything runs, every selected mutant is checked against the code: each edit's snippet
must occur exactly once in its file (after the edits before it), and each of its tests must
exist (the file, and the test function of a ``file::test`` node id). A stale mutant (the code
or the test moved on) stops the run at once with every stale mutant, its file and the reason,
exit status 3: update the mutant. ``--check`` does only this (a second, no tests run), as
tests/test_mutants.py does in CI, so a refactor that makes a mutant stale fails there.

The repository is snapshotted once at the start (editing it during a run changes nothing);
first the union of the selected tests runs once on an unmutated copy of the snapshot (the
baseline: a kill by a test that fails anyway would mean nothing; ``--no-baseline`` skips it). Writes
``mutation.json`` and ``mutation.md`` to ``--out`` and exits 1 when any mutant survived or
errored. Not part of CI: the whole list takes tens of minutes.

    python tests/mutation/mutation_test.py --check
    python tests/mutation/mutation_test.py --list
    python tests/mutation/mutation_test.py --only forward_d_instead_of_minus_d
    python tests/mutation/mutation_test.py --out results/mutation
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from mutants import MUTANTS, Mutant

REPO = Path(__file__).resolve().parents[2]
IGNORED_DIRS = {".git", ".venv", "__pycache__", ".pytest_cache", ".ruff_cache", ".hypothesis"}
IGNORED_TOP = {"runs", "results", "data", "build"}
DETECTED = ("killed", "timeout")


def repository_files(root: Path) -> list[str]:
    """Tracked and untracked-but-not-ignored files (git), else a walk without build output."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-co", "--exclude-standard", "-z"],
            cwd=root,
            capture_output=True,
            check=True,
        ).stdout
        return [p for p in out.decode().split("\0") if p and (root / p).is_file()]
    except (OSError, subprocess.CalledProcessError):
        files = []
        for dirpath, dirnames, filenames in os.walk(root):
            rel = Path(dirpath).relative_to(root)
            dirnames[:] = [
                d
                for d in dirnames
                if d not in IGNORED_DIRS and not (rel == Path(".") and d in IGNORED_TOP)
            ]
            files += [str(rel / f) for f in filenames if not f.endswith(".pyc")]
        return files


def copy_tree(root: Path, files: list[str], dest: Path) -> None:
    for rel in files:
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, target)


def missing_test(node: str, root: Path) -> str | None:
    """Why a mutant's test path or node id names nothing in ``root`` (None: it exists)."""
    path, _, name = node.partition("::")
    if not (root / path).exists():
        return f"{path}: test path not found"
    function = name.split("::")[-1].split("[")[0]
    if function and not re.search(
        rf"^\s*(?:async\s+)?def {re.escape(function)}\(", (root / path).read_text(), re.M
    ):
        return f"{path}: no test function {function}"
    return None


def stale_reason(mutant: Mutant, root: Path) -> str | None:
    """Why the mutant cannot be applied to ``root`` (None: every edit matches exactly once,
    after the edits before it, and every test it names exists)."""
    for node in mutant.tests:
        missing = missing_test(node, root)
        if missing:
            return missing
    texts: dict[str, str] = {}
    for edit in mutant.edits:
        path = root / edit.file
        if edit.file not in texts:
            if not path.is_file():
                return f"{edit.file}: file not found"
            texts[edit.file] = path.read_text(encoding="utf-8")
        count = texts[edit.file].count(edit.find)
        if count != 1:
            first = edit.find.strip().splitlines()[0] if edit.find.strip() else edit.find
            return f"{edit.file}: snippet found {count} times (expected once): {first[:70]!r}"
        texts[edit.file] = texts[edit.file].replace(edit.find, edit.replace)
    return None


def stale_mutants(selected: list[Mutant], root: Path) -> list[str]:
    """One line per stale mutant of ``selected`` against ``root``: name, file and reason."""
    return [f"{m.name}: {reason}" for m in selected if (reason := stale_reason(m, root))]


def apply_mutant(mutant: Mutant, copy: Path) -> None:
    for edit in mutant.edits:
        path = copy / edit.file
        text = path.read_text(encoding="utf-8")
        path.write_text(text.replace(edit.find, edit.replace, 1), encoding="utf-8")


def _env(copy: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(copy), env.get("PYTHONPATH")) if p)
    env["CI"] = "true"
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    shared = REPO.parent / "shared"
    if "NESP_SHARED" not in env and shared.is_dir():  # the copy has no ../shared beside it
        env["NESP_SHARED"] = str(shared)
    return env


def run_tests(copy: Path, tests: tuple[str, ...], timeout: float) -> dict:
    """Run pytest on ``tests`` inside ``copy``: exit code, seconds, first failure, log tail."""
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-rf", "-p", "no:cacheprovider", *tests]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            cmd, cwd=copy, env=_env(copy), capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode(errors="replace") if isinstance(exc.stdout, bytes) else ""
        return {"rc": None, "seconds": time.perf_counter() - t0, "failed": None, "tail": out}
    log = proc.stdout + proc.stderr
    failed = re.search(r"^(?:FAILED|ERROR) (\S+)", log, flags=re.MULTILINE)
    return {
        "rc": proc.returncode,
        "seconds": time.perf_counter() - t0,
        "failed": failed.group(1) if failed else None,
        "tail": log[-3000:],
    }


def verdict(rc: int | None) -> str:
    if rc is None:
        return "timeout"
    return {0: "survived", 1: "killed"}.get(rc, "error")


def covering_paths(tests: list[str]) -> tuple[str, ...]:
    """The test paths without those inside another one (a file in a listed folder, a node
    id in a listed file), in order."""

    def inside(p: str, q: str) -> bool:
        return p != q and (p.startswith(q + "::") or p.startswith(q.rstrip("/") + "/"))

    unique = list(dict.fromkeys(tests))
    return tuple(p for p in unique if not any(inside(p, q) for q in unique))


def run_mutant(mutant: Mutant, snapshot: Path, files: list[str], timeout: float) -> dict:
    with tempfile.TemporaryDirectory(prefix=f"mutant-{mutant.name}-") as tmp:
        copy = Path(tmp) / "repo"
        copy_tree(snapshot, files, copy)
        apply_mutant(mutant, copy)
        result = run_tests(copy, mutant.tests, timeout)
    return {**_describe(mutant), "verdict": verdict(result["rc"]), **result}


def _describe(mutant: Mutant) -> dict:
    return {
        "name": mutant.name,
        "area": mutant.area,
        "what": mutant.what,
        "listed": mutant.listed,
        "files": sorted({e.file for e in mutant.edits}),
        "tests": list(mutant.tests),
    }


def summarize(results: list[dict]) -> dict:
    counts = {v: sum(r["verdict"] == v for r in results) for v in (*DETECTED, "survived", "error")}
    detected = sum(r["verdict"] in DETECTED for r in results)
    listed = [r for r in results if r["listed"]]
    return {
        **counts,
        "mutants": len(results),
        "kill_rate": detected / len(results) if results else None,
        "listed": len(listed),
        "listed_killed": sum(r["verdict"] in DETECTED for r in listed),
    }


def markdown(results: list[dict], summary: dict, command: str, commit: str) -> str:
    rate = summary["kill_rate"]
    lines = [
        "# Mutation test",
        "",
        f"`{command}` at commit `{commit}`, {datetime.date.today().isoformat()}.",
        "",
        f"Kill rate {'n/a' if rate is None else f'{100 * rate:.0f} %'}: "
        f"{summary['killed']} killed, {summary['timeout']} timed out, "
        f"{summary['survived']} survived, {summary['error']} errors "
        f"of {summary['mutants']} mutants; named by the test audit: {summary['listed_killed']} "
        f"of {summary['listed']} killed.",
        "",
        "| mutant | area | audit | verdict | first failing test | s |",
        "|---|---|:---:|---|---|---:|",
    ]
    for r in results:
        failed = f"`{r['failed']}`" if r.get("failed") else ""
        secs = f"{r['seconds']:.0f}" if r.get("seconds") is not None else ""
        lines.append(
            f"| `{r['name']}` — {r['what']} | {r['area']} | {'✓' if r['listed'] else ''} | "
            f"{r['verdict']} | {failed} | {secs} |"
        )
    return "\n".join(lines) + "\n"


def _commit() -> str:
    """The checkout's commit, ``+changes`` when the working tree differs from it."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain"], cwd=REPO, capture_output=True, text=True
        ).stdout.strip()
    except OSError:
        return "unknown"
    return (head or "unknown") + ("+changes" if dirty else "")


def run_all(
    selected: list[Mutant], snapshot: Path, files: list[str], args: argparse.Namespace
) -> list[dict] | None:
    """The baseline, then every mutant (none of them stale: ``main`` checked); None when the
    baseline fails."""
    from tqdm import tqdm

    results: list[dict] = []
    runnable = selected
    if runnable and not args.no_baseline:
        tests = covering_paths([t for m in runnable for t in m.tests])
        print(f"baseline: {len(tests)} test paths on the unmutated code ...", flush=True)
        with tempfile.TemporaryDirectory(prefix="mutant-baseline-") as tmp:
            copy = Path(tmp) / "repo"
            copy_tree(snapshot, files, copy)
            base = run_tests(copy, tests, args.timeout * 2)
        if base["rc"] != 0:
            print(base["tail"], file=sys.stderr)
            print(
                f"baseline failed (exit {base['rc']}, {base['failed']}): fix the tests first",
                file=sys.stderr,
            )
            return None
        print(f"baseline passed in {base['seconds']:.0f} s", flush=True)

    bar = tqdm(total=len(runnable), desc="mutants", unit="mutant", dynamic_ncols=True)
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_mutant, m, snapshot, files, args.timeout) for m in runnable]
        for future in futures:
            r = future.result()
            results.append(r)
            detail = f" by {r['failed']}" if r["verdict"] == "killed" and r["failed"] else ""
            bar.write(f"{r['verdict']:9s} {r['name']} ({r['seconds']:.0f} s){detail}")
            bar.update(1)
    bar.close()
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    parser.add_argument(
        "--check",
        action="store_true",
        help="only check that every (selected) mutant applies and names existing tests; "
        "runs no tests, exit 3 when one is stale",
    )
    parser.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="NAME",
        help="run only these mutants (repeat or comma-separate)",
    )
    parser.add_argument(
        "--jobs", type=int, default=1, help="mutants run at once (default: 1; each runs pytest)"
    )
    parser.add_argument(
        "--timeout", type=float, default=600.0, help="seconds per mutant (default: 600)"
    )
    parser.add_argument(
        "--out", type=Path, default=REPO / "results" / "mutation", help="report folder"
    )
    parser.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    args = parser.parse_args(argv)
    if args.jobs < 1 or args.timeout <= 0:
        parser.error("--jobs and --timeout must be positive")

    names = [n for item in args.only for n in item.split(",") if n]
    known = {m.name for m in MUTANTS}
    unknown = [n for n in names if n not in known]
    if unknown:
        parser.error(f"--only: unknown mutants {unknown}; see --list")
    if len(known) != len(MUTANTS):
        parser.error("tests/mutation/mutants.py: mutant names are not unique")
    selected = [m for m in MUTANTS if not names or m.name in names]

    if args.list:
        for m in selected:
            stale = stale_reason(m, REPO)
            mark = "*" if m.listed else " "
            print(f"{mark} {m.name:40s} {m.area:16s} {'STALE: ' + stale if stale else m.what}")
            print(f"  {'':40s} tests: {' '.join(m.tests)}")
        print("\n* = named by the test audit")
        return 0

    stale = stale_mutants(selected, REPO)
    if stale:
        print(
            f"{len(stale)} of {len(selected)} mutants are stale (the code or the tests moved on; "
            "update tests/mutation/mutants.py):",
            file=sys.stderr,
        )
        for line in stale:
            print(f"  {line}", file=sys.stderr)
        return 3
    if args.check:
        print(f"all {len(selected)} mutants apply and name existing tests")
        return 0
    # imported only for a run: --check and --list stay a fraction of a second (numpy, tqdm)
    from nesp_s2l2.io.atomic import write_json_atomic, write_text_atomic

    files = repository_files(REPO)
    with tempfile.TemporaryDirectory(prefix="mutation-snapshot-") as tmp:
        snapshot = Path(tmp) / "repo"
        copy_tree(REPO, files, snapshot)
        results = run_all(selected, snapshot, files, args)
    if results is None:
        return 2

    order = {m.name: i for i, m in enumerate(MUTANTS)}
    results.sort(key=lambda r: order[r["name"]])
    summary = summarize(results)
    command = "python tests/mutation/mutation_test.py"
    command += f" --only {','.join(names)}" if names else ""
    report = markdown(results, summary, command, _commit())
    write_json_atomic(args.out / "mutation.json", {"summary": summary, "mutants": results})
    write_text_atomic(args.out / "mutation.md", report)
    print()
    print(report)
    print(f"wrote {args.out / 'mutation.json'} and {args.out / 'mutation.md'}")
    bad = summary["survived"] + summary["error"]
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
