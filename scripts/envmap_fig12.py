#!/usr/bin/env python3
"""Fig. 12(b): gradient statistics at cubemap face boundaries vs one pixel away.

Standard deviations of the gradient norm across the face seams and one pixel inside, for s0,
s1:2 in the cube frames, the S2L2 parameters and S2L2 read back as s1:2
(nesp_s2l2.experiments.envmap.fig12), on the Sponza map, the Mitsuba-rendered cube (64²,
128 spp, rendered into results/envmap/mitsuba on first use) and the analytic Rayleigh sky.

    python scripts/envmap_fig12.py

Writes results/envmap/fig12.{json,md} and docs/figures/envmap_fig12.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from data_gen.envmap_render import load_or_render
from nesp_s2l2.cli._args import add_sponza_argument
from nesp_s2l2.envmap import sky_map
from nesp_s2l2.experiments.envmap.fig12 import plot_fig12, run_fig12
from nesp_s2l2.experiments.envmap.figure_main import figure_main

REPO = Path(__file__).resolve().parents[1]


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_sponza_argument(parser, REPO)


def _run(args: argparse.Namespace):
    cube, _, _ = load_or_render(REPO / "results/envmap/mitsuba", 64, 128)
    sources = {"Sponza": args.sponza, "Mitsuba": cube, "Rayleigh sky": sky_map("cubemap", 64)}
    return run_fig12(sources)


def main(argv: list[str] | None = None) -> int:
    return figure_main("fig12", __doc__, _arguments, _run, plot_fig12, REPO, argv)


if __name__ == "__main__":
    raise SystemExit(main())
