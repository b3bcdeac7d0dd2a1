#!/usr/bin/env python3
"""Fig. 11: equirect maps re-projected to perspective views; RMSE per method.

The original cubemap → equirect (res × 2res) → its own six faces, both steps with the same
method, on the Sponza map and on the Mitsuba-rendered cube (64², 128 spp, rendered into
results/envmap/mitsuba on first use); for the rendered scene also four seam-crossing views
against Mitsuba renders of them (nesp_s2l2.experiments.envmap.fig11).

    python scripts/envmap_fig11.py [--res 128]

Writes results/envmap/fig11.{json,md} and docs/figures/envmap_fig11.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from data_gen.envmap_render import load_or_render
from nesp_s2l2.cli._args import add_sponza_argument, positive_int
from nesp_s2l2.experiments.envmap.fig11 import plot_fig11, run_fig11
from nesp_s2l2.experiments.envmap.figure_main import figure_main

REPO = Path(__file__).resolve().parents[1]


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--res", type=positive_int, default=128, help="equirect height (default: %(default)s)"
    )
    add_sponza_argument(parser, REPO)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _run(args: argparse.Namespace):
    cube, cameras, renders = load_or_render(REPO / "results/envmap/mitsuba", 64, 128)
    return run_fig11(args.sponza, cube, cameras, renders, args.res, not args.no_progress)


def main(argv: list[str] | None = None) -> int:
    return figure_main("fig11", __doc__, _arguments, _run, plot_fig11, REPO, argv)


if __name__ == "__main__":
    raise SystemExit(main())
