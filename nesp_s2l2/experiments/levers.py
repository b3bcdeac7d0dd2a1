"""The time-to-quality levers (docs/time_to_quality.md "The levers, measured"), regenerated.

Each lever is one training run of the seam demo: a preset, the overrides that make the row's
change, and a budget of ``seconds`` on the trainer's CPU-time clock (``train.clock=process``,
``train.threads=1``), so that a row means the same computation whether the machine is quiet or
shared. :func:`run_levers` trains them side by side (``train_in_subprocesses``, one thread
each) and :func:`lever_table` reads each run's ``metrics.json`` into the page's table.

The rows start from the earlier default (``configs/experiments/demo_300s.yaml`` at 90 s) and
arrive at today's (``configs/experiments/demo.yaml``); each names the row it changes.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nesp_s2l2.io.atomic import write_text_atomic
from nesp_s2l2.train.parallel import TrainJob, train_in_subprocesses

__all__ = ["Lever", "LEVERS", "lever_jobs", "run_levers", "lever_table"]

OLD = "configs/experiments/demo_300s.yaml"
GRID = ["sampler.grid_decay=0.3", "sampler.grid_update_every=16"]
FAST = [*GRID, "train.batch_rays=256", "model.pos_frequencies=6"]  # the "256 rays + 6" row
CLOCK = ["train.clock=process", "train.threads=1", "train.bare_mlp_every=0"]


@dataclass(frozen=True)
class Lever:
    """One row: ``name`` (run folder), ``group`` and ``change`` (the table's words), the
    preset and overrides of the run."""

    name: str
    group: str
    change: str
    overrides: list[str] = field(default_factory=list)
    config: str = OLD
    against: str | None = None  # the row whose s0 PSNR the effect is measured against
    kept: bool = False  # part of today's default


LEVERS: list[Lever] = [
    Lever(
        "start",
        "start",
        "the earlier default (demo_300s.yaml: 1024 rays, 8 position "
        "frequencies, grid decay 0.7 every 32 steps, exponential lr)",
    ),
    Lever(
        "grid",
        "grid warm-up",
        "grid decay 0.3, a quarter of the cells every 16 steps",
        GRID,
        against="start",
        kept=True,
    ),
    Lever(
        "grid_t005",
        "grid warm-up",
        "… and prune sooner: threshold 0.05",
        [*GRID, "sampler.grid_threshold=0.05"],
        against="grid",
    ),
    Lever(
        "grid_t02",
        "grid warm-up",
        "… threshold 0.2",
        [*GRID, "sampler.grid_threshold=0.2"],
        against="grid",
    ),
    Lever(
        "grid_t002",
        "grid warm-up",
        "… threshold 0.02",
        [*GRID, "sampler.grid_threshold=0.02"],
        against="grid",
    ),
    Lever(
        "rays512",
        "cheaper start",
        "512 rays per step (grid as kept)",
        [*GRID, "train.batch_rays=512"],
        against="grid",
    ),
    Lever(
        "freq6",
        "encoding",
        "6 position frequencies (1024 rays)",
        [*GRID, "model.pos_frequencies=6"],
        against="grid",
    ),
    Lever(
        "bias1",
        "density init",
        "density bias −1 instead of −3 (1024 rays)",
        [*GRID, "model.density_bias=-1.0"],
        against="grid",
    ),
    Lever(
        "rays512_freq6",
        "cheaper start",
        "512 rays + 6 frequencies",
        [*GRID, "train.batch_rays=512", "model.pos_frequencies=6"],
        against="grid",
    ),
    Lever(
        "rays256_freq6",
        "cheaper start",
        "256 rays + 6 frequencies",
        FAST,
        against="rays512_freq6",
        kept=True,
    ),
    Lever(
        "rays128",
        "cheaper start",
        "128 rays (grid every 32 steps)",
        [*FAST, "train.batch_rays=128", "sampler.grid_update_every=32"],
        against="rays256_freq6",
    ),
    Lever(
        "grid32",
        "grid cost",
        "256 rays, grid refreshed every 32 steps",
        [*FAST, "sampler.grid_update_every=32"],
        against="rays256_freq6",
    ),
    Lever(
        "grid64",
        "grid cost",
        "256 rays, grid refreshed every 64 steps",
        [*FAST, "sampler.grid_update_every=64"],
        against="rays256_freq6",
    ),
    Lever(
        "lrf5e-5", "lr", "lr_final 5e-5 (1024 rays)", [*GRID, "train.lr_final=5e-5"], against="grid"
    ),
    Lever(
        "lr2e-3",
        "lr",
        "lr 2e-3 → 2e-4 (1024 rays)",
        [*GRID, "train.lr=2e-3", "train.lr_final=2e-4"],
        against="grid",
    ),
    Lever(
        "lr7e-3",
        "lr",
        "lr 7e-3 → 7e-4 (512 rays, 6 frequencies)",
        [
            *GRID,
            "train.batch_rays=512",
            "model.pos_frequencies=6",
            "train.lr=7e-3",
            "train.lr_final=7e-4",
        ],
        against="rays512_freq6",
    ),
    Lever(
        "lrf2.5e-4",
        "lr",
        "lr_final 2.5e-4 (256 rays)",
        [*FAST, "train.lr_final=2.5e-4"],
        against="rays256_freq6",
    ),
    Lever(
        "lrf1e-3",
        "lr",
        "lr_final 1e-3 (256 rays)",
        [*FAST, "train.lr_final=1e-3"],
        against="rays256_freq6",
    ),
    Lever(
        "cosine",
        "lr",
        "cosine schedule 5e-3 → 5e-4 (256 rays): today's default",
        config="configs/experiments/demo.yaml",
        against="rays256_freq6",
        kept=True,
    ),
    Lever(
        "freq7",
        "encoding",
        "7 position frequencies (cosine, 256 rays)",
        ["model.pos_frequencies=7"],
        "configs/experiments/demo.yaml",
        against="cosine",
    ),
    Lever(
        "freq5",
        "encoding",
        "5 position frequencies (cosine, 256 rays)",
        ["model.pos_frequencies=5"],
        "configs/experiments/demo.yaml",
        against="cosine",
    ),
    Lever(
        "seed1",
        "seeds",
        "today's default, seed 1",
        ["train.seed=1"],
        "configs/experiments/demo.yaml",
        against="cosine",
    ),
    Lever(
        "seed2",
        "seeds",
        "today's default, seed 2",
        ["train.seed=2"],
        "configs/experiments/demo.yaml",
        against="cosine",
    ),
    Lever(
        "duff",
        "Duff",
        "today's default, Duff head",
        ["model.head=duff"],
        "configs/experiments/demo.yaml",
        against="cosine",
    ),
]


def lever_jobs(out: str | os.PathLike[str], seconds: float = 90.0, only: list[str] | None = None):
    """The :class:`TrainJob` of each lever (``only``: those names), ``seconds`` of CPU time."""
    if seconds <= 0:
        raise ValueError(f"seconds: expected a positive budget, got {seconds}")
    names = {lv.name for lv in LEVERS}
    unknown = sorted(set(only or ()) - names)
    if unknown:
        raise ValueError(f"only: unknown levers {unknown} (known: {sorted(names)})")
    return [
        TrainJob(
            lv.name,
            lv.config,
            Path(out) / lv.name,
            [
                *lv.overrides,
                *CLOCK,
                f"train.max_seconds={seconds:g}",
                "train.steps=100000",
                f"name=lever_{lv.name}",
            ],
        )
        for lv in LEVERS
        if only is None or lv.name in only
    ]


def run_levers(
    out: str | os.PathLike[str],
    seconds: float = 90.0,
    parallel: int = 2,
    only: list[str] | None = None,
    progress: bool = True,
) -> Path:
    """Train (or reuse) every lever's run under ``out`` and write ``out/levers.md``."""
    train_in_subprocesses(lever_jobs(out, seconds, only), parallel=parallel, progress=progress)
    return write_text_atomic(Path(out) / "levers.md", lever_table(out, only))


def lever_table(out: str | os.PathLike[str], only: list[str] | None = None) -> str:
    """The markdown table of the runs under ``out`` (steps, samples per ray, s0 PSNR, J, Jex)."""
    lines = [
        "| lever | change | steps | spr | s0 PSNR | J | Jex | effect |",
        "|---|---|---:|---:|---:|---:|---:|---|",
    ]
    psnr = {}
    for lv in LEVERS:
        if only is not None and lv.name not in only:
            continue
        path = Path(out) / lv.name / "metrics.json"
        if not path.is_file():
            lines.append(f"| {lv.group} | {lv.change} | not run | | | | | |")
            continue
        m: dict[str, Any] = json.loads(path.read_text())
        psnr[lv.name] = m["s0_psnr"]
        effect = ""
        if lv.against in psnr:
            delta = m["s0_psnr"] - psnr[lv.against]
            effect = f"{delta:+.1f} dB against {lv.against}" + (" (kept)" if lv.kept else "")
        lines.append(
            f"| {lv.group} | {lv.change} | {m['steps']} | {m['samples_per_ray']:.1f} | "
            f"{m['s0_psnr']:.2f} dB | {m['jump_score']:.2f} | {m['jump_excess']:.3f} | {effect} |"
        )
    return "\n".join(lines) + "\n"
