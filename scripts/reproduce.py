#!/usr/bin/env python3
"""Regenerate every table and figure of the README into results/ (one script per step);
README.md ("Reproducing") lists what the docs show that these steps do not make.

Steps (each a subprocess of this Python, its log in results/logs/<step>.log):

    fig5, fig6c          math core reproductions (paper Figs. 5, 6c)
    bench_s2l2           S2L2 round trip vs one frame rotation (throughput ratio)
    bench_datagen        nesp-datagen seconds per view, scalar vs LLVM
    envmap_fig8 … 12     environment-map figures (these scripts also refresh
                         docs/figures/envmap_*.png, as they always do)
    rf_demo              the radiance-field seam demo (train S2L2 + Duff, render, table)
    time_to_quality      README's headline table and chart: S2L2 and Duff over 3 seeds at the
                         demo's budget, the NeSpoF-like preset (refreshes
                         docs/figures/time_to_quality.png; 20–30 minutes)
    sweep                speed against accuracy, Pareto fronts, the default-model rule
    world_pose           Fig. 13: direction-only over 50 poses + full training over poses
    camera_motion        Fig. 14: the Duff seam under camera translation and roll
    stability            gradients at singular directions, float32 vs float64
    spectral             spectral fields: S2L2 vs Duff per band, held-out wavelengths,
                         λ-conditioned vs band-as-channel (refreshes docs/figures/spectral_*)
    mueller_interp       frame-free Mueller matrices: a tabulated pBRDF interpolated three ways
                         near the θφ pole and the Duff seam (docs/figures/mueller_interp_*)
    mueller_render       a pplastic sphere rendered from the tables, against Mitsuba
                         (refreshes docs/figures/mueller_render.png)
    bench_mueller        M̃ r against a 4 × 4 with two frame rotations; table memory
    levers               the time-to-quality lever table (24 runs on the CPU-time clock;
                         full mode only, about 25 minutes)

--quick runs CI sizes (a few minutes in all; the envmap figures that render Mitsuba cubes
are left out) into the same folders with a ``_quick`` suffix, and leaves the envmap figures
in docs/figures as they were (the low-resolution ones a quick step writes there are moved to
results/quick_figures/; no other file is touched). Missing
scripts are reported as such. results/REPRODUCE.md lists every step: status, seconds,
command, log.

    python scripts/reproduce.py            # everything, full sizes (1.5 hours or more on 2 cores)
    python scripts/reproduce.py --quick    # CI
    python scripts/reproduce.py --only sweep,stability
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nesp_s2l2.experiments.reproduce import Step, run_steps

REPO = Path(__file__).resolve().parents[1]

TINY_RF = [
    "data.root=data/tiny",
    "data.generate=configs/data/tiny.yaml",
    "train.max_seconds=15",
    "train.batch_rays=1024",
    "sampler.num_samples=64",
    "train.bare_mlp_every=0",
    "train.threads=1",
]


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
        "time_to_quality",
        "time_to_quality.py",
        [
            "--out",
            "results/time_to_quality",
            "--figure",
            "docs/figures/time_to_quality.png",
            "--no-progress",
        ],
        [
            "--out",
            "results/time_to_quality_quick",
            "--seeds",
            "0",
            "--no-peer",
            "--no-progress",
            *TINY_RF,
        ],
        figures=("time_to_quality.png",),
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

STEPS += [
    Step(
        "mueller_interp",
        "mueller_interp.py",
        ["--all", "--figures", "docs/figures", "--storage-bench"],
        ["--evaluator", "analytic", "--out", "results/mueller_interp_quick"],
        timeout_full=2400.0,
        figures=("mueller_interp_*.png",),
    ),
    Step(
        "mueller_render",
        "mueller_render.py",
        ["--out", "results/mueller_render"],
        [
            "--out",
            "results/mueller_render_quick",
            "--width",
            "16",
            "--spp",
            "64",
            "--env-res",
            "16",
            "--mitsuba-env-res",
            "64",
            "--table-theta",
            "7",
            "--table-phi",
            "24",
            "--figure",
            "none",
        ],
        timeout_full=1800.0,
        figures=("mueller_render.png",),
    ),
    Step("levers", "levers.py", ["--out", "results/levers", "--no-progress"], None),
    Step(
        "bench_mueller",
        "bench_mueller.py",
        ["--out", "results/mueller_cost"],
        ["--pairs", "16384", "--repeats", "2", "--out", "results/mueller_cost_quick"],
    ),
]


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
    return run_steps(steps, STEPS, args.quick, REPO)


if __name__ == "__main__":
    sys.exit(main())
