#!/usr/bin/env python3
"""Speed-against-accuracy sweep: train every point of a YAML spec, chart the Pareto fronts.

For each head × scene × grid point × seed of the spec (configs/sweeps/<name>.yaml, keys in
nesp_s2l2/eval/sweep.py), trains with the nesp-train Trainer on the base experiment config
plus the point's overrides, counts the FLOPs of one training step per ray
(torch.utils.flop_counter), and writes into --out:

    results.csv     one row per finished point (head, width, depth, train_seconds,
                    flops_per_ray, samples_per_second, s0_psnr, s1/s2 RMSE, band_rmse,
                    jump_score, jump_excess, ...)
    pareto.png      s0 PSNR against training time and against counted FLOPs, one curve per
                    head, the Pareto front marked, the selected default starred
    selection.json, summary.md   the "no more than a scene needs" default per scene/head
    points/<id>/    the run folder of every point

Re-running skips finished points (and continues an interrupted one from its checkpoint).

    python scripts/sweep.py --spec configs/sweeps/tiny.yaml --out results/sweep_tiny
    python scripts/sweep.py --spec configs/sweeps/real.yaml --out results/sweep_real
"""

from __future__ import annotations

import argparse
import sys

from nesp_s2l2.experiments.sweep import expand_points, load_sweep_spec, run_sweep


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--spec", required=True, help="sweep spec YAML (configs/sweeps/)")
    parser.add_argument("--out", required=True, help="sweep folder (created; resumable)")
    parser.add_argument(
        "--max-points",
        type=int,
        default=None,
        help="train at most this many unfinished points, then stop",
    )
    parser.add_argument(
        "--list", action="store_true", help="print the points (id and overrides) and exit"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        spec = load_sweep_spec(args.spec)
        if args.list:
            for p in expand_points(spec):
                print(p.point_id, " ".join(p.overrides[len(spec.overrides) :]))
            return 0
        rows = run_sweep(spec, args.out, progress=not args.no_progress, max_points=args.max_points)
    except (ValueError, FileNotFoundError) as exc:
        print(f"sweep: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\nsweep: interrupted; re-run the same command to continue", file=sys.stderr)
        return 130
    print(
        f"[sweep] {len(rows)} points in {args.out}/results.csv, chart {args.out}/pareto.png, "
        f"defaults in {args.out}/summary.md"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
