"""The runner of ``scripts/reproduce.py``: each :class:`Step` is a script of ``scripts/`` run
as a subprocess of this Python (:func:`run_step`, its log in ``results/logs/<step>.log``);
:func:`run_steps` runs a list of them and merges their records with those of earlier runs of the
same mode into ``results/REPRODUCE[_quick].json`` and ``.md`` (status, seconds, command, log).
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from nesp_s2l2.io.atomic import atomic_path, write_text_atomic

__all__ = ["Step", "run_step", "run_steps"]


@dataclass
class Step:
    name: str
    script: str
    full: list[str] | None  # arguments of the full run (None: not run)
    quick: list[str] | None  # arguments of the --quick run (None: not run in quick mode)
    timeout_full: float = 3600.0
    timeout_quick: float = 420.0
    # docs/figures files the script writes (globs): kept as they were in --quick mode.
    figures: tuple[str, ...] = ()


def _matching(folder: Path, patterns: tuple[str, ...]) -> list[Path]:
    return sorted({p for pat in patterns for p in folder.glob(pat) if p.is_file()})


def _snapshot(folder: Path, patterns: tuple[str, ...]) -> dict[Path, bytes]:
    """Bytes of the files in ``folder`` matching ``patterns`` (only the step's own figures:
    other people's files in a shared checkout are never touched)."""
    return {p: p.read_bytes() for p in _matching(folder, patterns)}


def _restore(
    before: dict[Path, bytes], folder: Path, patterns: tuple[str, ...], keep: Path
) -> list[Path]:
    """Move the step's figures it rewrote in ``folder`` to ``keep``; put the old bytes back."""
    moved = []
    for p in _matching(folder, patterns):
        if not p.is_file():
            continue
        new = p.read_bytes()
        if before.get(p) == new:
            continue
        keep.mkdir(parents=True, exist_ok=True)
        (keep / p.name).write_bytes(new)
        moved.append(keep / p.name)
        if p in before:
            with atomic_path(p) as tmp:
                tmp.write_bytes(before[p])
        else:
            p.unlink()
    return moved


def run_step(step: Step, quick: bool, logs: Path, repo: Path) -> dict:
    """Run one step's script (a subprocess of this Python, in ``repo``, its log in ``logs``);
    its record: status, seconds, command, log. In quick mode the step's figures in
    ``docs/figures`` are put back as they were (the new ones go to ``results/quick_figures``)."""
    results, figures = repo / "results", repo / "docs" / "figures"
    args = step.quick if quick else step.full
    script = repo / "scripts" / step.script
    cmd = [sys.executable, str(script.relative_to(repo)), *(args or [])]
    record = {
        "step": step.name,
        "command": " ".join(shlex.quote(c) for c in cmd),
        "status": "",
        "seconds": 0.0,
        "log": "",
    }
    if args is None:
        record["status"] = "not in quick mode" if quick else "not run"
        return record
    if not script.is_file():
        record["status"] = f"missing (scripts/{step.script})"
        return record
    log = logs / f"{step.name}{'_quick' if quick else ''}.log"
    record["log"] = str(log.relative_to(repo))
    before = _snapshot(figures, step.figures) if quick else {}
    t0 = time.perf_counter()
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "MPLBACKEND": "Agg"}
    with open(log, "w") as fh:
        fh.write(f"$ {record['command']}\n")
        fh.flush()
        try:
            proc = subprocess.run(
                cmd,
                cwd=repo,
                stdout=fh,
                stderr=subprocess.STDOUT,
                env=env,
                timeout=step.timeout_quick if quick else step.timeout_full,
            )
            record["status"] = "ok" if proc.returncode == 0 else f"failed (exit {proc.returncode})"
        except subprocess.TimeoutExpired:
            record["status"] = "timed out"
    record["seconds"] = time.perf_counter() - t0
    if quick:
        moved = _restore(before, figures, step.figures, results / "quick_figures")
        if moved:
            record["status"] += f"; {len(moved)} figure(s) → results/quick_figures/"
    return record


def run_steps(steps: list[Step], order: list[Step], quick: bool, repo: str | Path) -> int:
    """Run ``steps`` in ``repo``, write the summary (its rows in the order of ``order``, every
    step of the script); 1 when a step failed."""
    repo = Path(repo)
    results = repo / "results"
    logs = results / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    records = []
    t0 = time.perf_counter()
    for s in steps:
        print(f"[reproduce] {s.name} …", flush=True)
        r = run_step(s, quick, logs, repo)
        records.append(r)
        print(f"[reproduce] {s.name}: {r['status']} ({r['seconds']:.0f} s) {r['log']}", flush=True)
    # Merge with the records of earlier runs of the same mode (steps not re-run keep theirs).
    name = "REPRODUCE_quick" if quick else "REPRODUCE"
    store = results / f"{name}.json"
    merged: dict[str, dict] = json.loads(store.read_text()) if store.is_file() else {}
    merged.update({r["step"]: r for r in records})
    lines = [
        f"# reproduce.py{' --quick' if quick else ''} (last call: "
        f"{time.perf_counter() - t0:.0f} s)",
        "",
        "| step | status | seconds | command | log |",
        "|---|---|---|---|---|",
    ]
    for n in [s.name for s in order if s.name in merged]:
        r = merged[n]
        lines.append(
            f"| {r['step']} | {r['status']} | {r['seconds']:.0f} | `{r['command']}` | {r['log']} |"
        )
    for path, text in (
        (store, json.dumps(merged, indent=1)),
        (results / f"{name}.md", "\n".join(lines) + "\n"),
    ):
        write_text_atomic(path, text)
    print(f"[reproduce] summary: {results / name}.md")
    failed = [
        r for r in records if not (r["status"].startswith("ok") or r["status"].startswith("not"))
    ]
    return 1 if failed else 0
