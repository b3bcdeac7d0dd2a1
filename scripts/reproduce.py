#!/usr/bin/env python3
"""Regenerate every table and figure of the README into results/ (one script per step).

Steps (each a subprocess of this Python, its log in results/logs/<step>.log):

    fig5, fig6c          math core reproductions (paper Figs. 5, 6c)
    bench_s2l2           S2L2 round trip vs one frame rotation (throughput ratio)
    bench_datagen        nesp-datagen seconds per view, scalar vs LLVM
    envmap_fig8 … 12     environment-map figures (these scripts also refresh
                         docs/figures/envmap_*.png, as they always do)
    rf_demo              the radiance-field seam demo (train S2L2 + Duff, render, table)
    sweep                speed against accuracy, Pareto fronts, the default-model rule
    world_pose           Fig. 13: direction-only over 50 poses + full training over poses
    camera_motion        Fig. 14: the Duff seam under camera translation and roll
    stability            gradients at singular directions, float32 vs float64
    spectral             spectral fields: S2L2 vs Duff per band, held-out wavelengths,
                         λ-conditioned vs band-as-channel (refreshes docs/figures/spectral_*)

--quick runs CI sizes (a few minutes in all; the envmap figures that render Mitsuba cubes
are left out) into the same folders with a ``_quick`` suffix, and leaves the envmap figures
in docs/figures as they were (the low-resolution ones a quick step writes there are moved to
results/quick_figures/; no other file is touched). Missing
scripts are reported as such. results/REPRODUCE.md lists every step: status, seconds,
command, log.

    python scripts/reproduce.py            # everything, full sizes (about an hour on 2 cores)
    python scripts/reproduce.py --quick    # CI
    python scripts/reproduce.py --only sweep,stability
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from nesp_s2l2.io.atomic import atomic_path, write_text_atomic

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "results"
FIGURES = REPO / "docs" / "figures"

TINY_RF = [
    "data.root=data/tiny",
    "data.generate=configs/data/tiny.yaml",
    "train.max_seconds=15",
    "train.batch_rays=1024",
    "sampler.num_samples=64",
    "train.bare_mlp_every=0",
    "train.threads=1",
]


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


STEPS = [
    Step(
        "fig5",
        "fig5.py",
        ["--out", "results/fig5"],
        ["--out", "results/fig5_quick", "--samples", "400"],
    ),
    Step(
        "fig6c",
        "fig6c.py",
        ["--out", "results/fig6c"],
        ["--out", "results/fig6c_quick", "--dirs", "30", "--angles", "20"],
    ),
    Step(
        "bench_s2l2",
        "bench_s2l2.py",
        ["--out", "results/bench_s2l2"],
        ["--out", "results/bench_s2l2_quick", "--rays", "100000", "--repeats", "3"],
    ),
    Step(
        "bench_datagen",
        "bench_datagen.py",
        [
            "--config",
            "singularity",
            "--res",
            "64",
            "128",
            "--spp",
            "64",
            "--views",
            "4",
            "--out",
            "results/bench_datagen.json",
        ],
        [
            "--config",
            "tiny",
            "--res",
            "24",
            "--spp",
            "16",
            "--views",
            "2",
            "--out",
            "results/bench_datagen_quick.json",
        ],
    ),
    Step("envmap_fig8", "envmap_fig8.py", [], None),
    Step("envmap_fig9", "envmap_fig9.py", [], ["--res", "32"], figures=("envmap_fig9*.png",)),
    Step(
        "envmap_fig10",
        "envmap_fig10.py",
        [],
        ["--res", "32", "--orders", "4,8"],
        figures=("envmap_fig10*.png",),
    ),
    Step("envmap_fig11", "envmap_fig11.py", [], None),
    Step("envmap_fig12", "envmap_fig12.py", [], None),
    Step(
        "rf_demo",
        "demo_rf.py",
        ["--out", "results/rf_demo"],
        ["--out", "results/rf_demo_quick", *TINY_RF],
    ),
    Step(
        "sweep",
        "sweep.py",
        ["--spec", "configs/sweeps/real.yaml", "--out", "results/sweep_real", "--no-progress"],
        ["--spec", "configs/sweeps/tiny.yaml", "--out", "results/sweep_tiny", "--no-progress"],
    ),
    Step(
        "world_pose",
        "world_pose.py",
        ["--out", "results/world_pose"],
        ["--out", "results/world_pose_quick", "--quick", "--train-seconds", "15"],
    ),
    Step(
        "camera_motion",
        "camera_motion.py",
        [
            "--out",
            "results/camera_motion",
            "--run-duff",
            "results/rf_demo/duff",
            "--run-s2l2",
            "results/rf_demo/s2l2",
        ],
        [
            "--out",
            "results/camera_motion_quick",
            "--run-duff",
            "results/rf_demo_quick/duff",
            "--run-s2l2",
            "results/rf_demo_quick/s2l2",
        ],
    ),
    Step(
        "stability",
        "stability.py",
        ["--out", "results/stability"],
        ["--out", "results/stability_quick", "--steps", "20"],
    ),
    Step(
        "spectral",
        "spectral_evidence.py",
        ["--out", "results/spectral", "--figures", "docs/figures", "--no-progress"],
        [
            "--config",
            "configs/experiments/spectral_tiny.yaml",
            "--out",
            "results/spectral_quick",
            "--no-progress",
            "train.steps=20",
            "train.eval_every=10",
        ],
        timeout_full=1800.0,
        figures=("spectral_*.png",),
    ),
]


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


def run_step(step: Step, quick: bool, logs: Path) -> dict:
    args = step.quick if quick else step.full
    script = REPO / "scripts" / step.script
    cmd = [sys.executable, str(script.relative_to(REPO)), *(args or [])]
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
    record["log"] = str(log.relative_to(REPO))
    before = _snapshot(FIGURES, step.figures) if quick else {}
    t0 = time.perf_counter()
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "MPLBACKEND": "Agg"}
    with open(log, "w") as fh:
        fh.write(f"$ {record['command']}\n")
        fh.flush()
        try:
            proc = subprocess.run(
                cmd,
                cwd=REPO,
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
        moved = _restore(before, FIGURES, step.figures, RESULTS / "quick_figures")
        if moved:
            record["status"] += f"; {len(moved)} figure(s) → results/quick_figures/"
    return record


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--quick", action="store_true", help="CI sizes (a few minutes)")
    p.add_argument("--only", help="comma-separated step names to run")
    p.add_argument("--skip", default="", help="comma-separated step names to skip")
    p.add_argument("--list", action="store_true", help="print the steps and commands, exit")
    args = p.parse_args(argv)
    names = [s.name for s in STEPS]
    only = args.only.split(",") if args.only else names
    skip = set(filter(None, args.skip.split(",")))
    for n in [*only, *skip]:
        if n not in names:
            p.error(f"unknown step {n!r}; steps: {', '.join(names)}")
    steps = [s for s in STEPS if s.name in only and s.name not in skip]
    if args.list:
        for s in steps:
            a = s.quick if args.quick else s.full
            print(f"{s.name:14s} " + ("(not run)" if a is None else " ".join([s.script, *a])))
        return 0
    logs = RESULTS / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    records = []
    t0 = time.perf_counter()
    for s in steps:
        print(f"[reproduce] {s.name} …", flush=True)
        r = run_step(s, args.quick, logs)
        records.append(r)
        print(f"[reproduce] {s.name}: {r['status']} ({r['seconds']:.0f} s) {r['log']}", flush=True)
    # Merge with the records of earlier runs of the same mode (steps not re-run keep theirs).
    name = "REPRODUCE_quick" if args.quick else "REPRODUCE"
    store = RESULTS / f"{name}.json"
    merged: dict[str, dict] = json.loads(store.read_text()) if store.is_file() else {}
    merged.update({r["step"]: r for r in records})
    lines = [
        f"# reproduce.py{' --quick' if args.quick else ''} (last call: "
        f"{time.perf_counter() - t0:.0f} s)",
        "",
        "| step | status | seconds | command | log |",
        "|---|---|---|---|---|",
    ]
    for n in [s.name for s in STEPS if s.name in merged]:
        r = merged[n]
        lines.append(
            f"| {r['step']} | {r['status']} | {r['seconds']:.0f} | `{r['command']}` | {r['log']} |"
        )
    for path, text in (
        (store, json.dumps(merged, indent=1)),
        (RESULTS / f"{name}.md", "\n".join(lines) + "\n"),
    ):
        write_text_atomic(path, text)
    print(f"[reproduce] summary: {RESULTS / name}.md")
    failed = [
        r for r in records if not (r["status"].startswith("ok") or r["status"].startswith("not"))
    ]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
