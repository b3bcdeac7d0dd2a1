#!/usr/bin/env python3
"""Fig. 9: cubemap → equirect. Top-row check (Sponza + synthetic) and polarizer RMSE (9(c)).

The top row of the equirect made from the Sponza cube must keep ‖(s1, s2)‖ = (4, 4, 5) and
turn twice (S2L2: 3.9993, 3.9993, 4.9991 at 128 rows; renormalized 4.0000, 4.0000, 5.0000);
Fig. 9(c) compares the polarizer intensity ½(s0 + s1) of the resampled Rayleigh sky with the
exact one (nesp_s2l2.experiments.envmap.fig9).

    python scripts/envmap_fig9.py [--res 128]

Writes results/envmap/fig9.{json,md} and docs/figures/envmap_fig9.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nesp_s2l2.cli._args import add_sponza_argument, positive_int
from nesp_s2l2.experiments.envmap.fig9 import plot_fig9, run_fig9
from nesp_s2l2.experiments.envmap.figure_main import figure_main

REPO = Path(__file__).resolve().parents[1]


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--res",
        type=positive_int,
        default=128,
        help="equirect height, width 2·res (default: %(default)s)",
    )
    add_sponza_argument(parser, REPO)


def _run(args: argparse.Namespace):
    return run_fig9(args.sponza, args.res)


def main(argv: list[str] | None = None) -> int:
    return figure_main("fig9", __doc__, _arguments, _run, plot_fig9, REPO, argv)


if __name__ == "__main__":
    raise SystemExit(main())
