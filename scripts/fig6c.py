#!/usr/bin/env python3
"""Reproduce the paper's Fig. 6(c): interpolating two Stokes vectors under many world poses.

For each δ (angle between the two rays) and each method — θφ, Duff and Mitsuba-camera frame
fields, S2L2 and renormalized S2L2 — prints mean and std over the world poses of the
interpolated (s1, s2) in the parallel-transported frame (reference (1, 0)), in float64, and
writes ``fig6c.md`` and ``fig6c.png`` to ``--out``.

    python scripts/fig6c.py --out results/fig6c --delta 30 90
"""

from __future__ import annotations

import argparse

from nesp_s2l2.experiments.fig6c import markdown_table, run_fig6c, write_fig6c


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--out", default="results/fig6c", help="output folder (default: %(default)s)"
    )
    parser.add_argument(
        "--delta",
        type=float,
        nargs="+",
        default=[30.0, 90.0],
        help="angles between the two rays in degrees (default: %(default)s)",
    )
    parser.add_argument(
        "--dirs", type=int, default=200, help="spherical-Fibonacci rotation axes (default: 200)"
    )
    parser.add_argument(
        "--angles", type=int, default=100, help="rotation angles per axis (default: 100)"
    )
    args = parser.parse_args(argv)
    results = [run_fig6c(d, args.dirs, args.angles) for d in args.delta]
    print(markdown_table(results))
    for kind, path in write_fig6c(results, args.out).items():
        print(f"wrote {kind}: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
