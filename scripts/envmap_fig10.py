#!/usr/bin/env python3
"""Fig. 10: time and error of the PSH frequency-domain baseline at several orders vs S2L2.

Cubemap 64² → equirect (res × 2res) of the analytic sky, with and without an unpolarized
ground, in ONE run, torch on one thread (nesp_s2l2.experiments.envmap.fig10): wall and CPU
time of each method, and the RMSE of the polarizer intensity and of (s1, s2) against the exact
sky. Compare ratios within one run.

    python scripts/envmap_fig10.py [--res 128] [--orders 4,8,16,24,32,48]

Writes results/envmap/fig10.{json,md} and docs/figures/envmap_fig10.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nesp_s2l2.cli._args import positive_int, positive_int_list
from nesp_s2l2.experiments.envmap.fig10 import DEFAULT_ORDERS, plot_fig10, run_fig10
from nesp_s2l2.experiments.envmap.figure_main import figure_main

REPO = Path(__file__).resolve().parents[1]


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--res", type=positive_int, default=128, help="equirect height (default: %(default)s)"
    )
    parser.add_argument(
        "--orders",
        type=positive_int_list,
        default=list(DEFAULT_ORDERS),
        help="PSH orders, comma-separated (default: 4,8,16,24,32,48)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _run(args: argparse.Namespace):
    return run_fig10(args.res, args.orders, progress=not args.no_progress)


def main(argv: list[str] | None = None) -> int:
    return figure_main("fig10", __doc__, _arguments, _run, plot_fig10, REPO, argv)


if __name__ == "__main__":
    raise SystemExit(main())
