"""Benchmark of the capture path on ``configs/data/capture_textured.yaml``: raw DoFP frames →
``nesp-capture`` → poses against ground truth → fields trained on recovered vs true poses →
the Duff seam in COLMAP's world vs the levelled one
(:mod:`nesp_s2l2.experiments.capture_benchmark` describes each part).

Usage (this 2-core machine: ≤ 15 min with the defaults, 10 runs of 150 steps, the render
included)::

    python scripts/bench_capture.py [--out runs/bench_capture] [--steps 150] [--seeds 2]

Writes ``<out>/summary.json`` and ``<out>/summary.md``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from nesp_s2l2.experiments.capture_benchmark import run_capture_benchmark, summary_table

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="runs/bench_capture", help="output folder")
    parser.add_argument("--data", default="data/capture_textured", help="rendered preset")
    parser.add_argument(
        "--steps", type=int, default=150, help="training steps per run (equal for every field)"
    )
    parser.add_argument("--seeds", type=int, default=2, help="training seeds per field")
    parser.add_argument("--jobs", type=int, default=2, help="nesp-train runs side by side")
    args = parser.parse_args(argv)
    summary = run_capture_benchmark(args.out, args.data, args.steps, args.seeds, args.jobs, REPO)
    print(summary_table(summary))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    raise SystemExit(main())
