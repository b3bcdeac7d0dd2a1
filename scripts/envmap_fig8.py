#!/usr/bin/env python3
"""Fig. 8: a cubemap downsampled ×4 and upsampled back, cubemap-frame vs S2L2 interpolation.

Errors against the original (all pixels, within 2 px of a face seam, interior) and crops
across seams (nesp_s2l2.experiments.envmap.fig8). Uses the Sponza cube (64² → 16² → 64²)
and the Mitsuba-rendered cube of scripts/envmap_mitsuba.py (128² → 32² → 128², rendered into
results/envmap/mitsuba on first use).

    python scripts/envmap_fig8.py

Writes results/envmap/fig8.{json,md} and docs/figures/envmap_fig8.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from data_gen.envmap_render import load_or_render
from nesp_s2l2.cli._args import add_sponza_argument
from nesp_s2l2.experiments.envmap.fig8 import plot_fig8, run_fig8
from nesp_s2l2.experiments.envmap.figure_main import figure_main

REPO = Path(__file__).resolve().parents[1]


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_sponza_argument(parser, REPO)


def _run(args: argparse.Namespace):
    rendered, _, _ = load_or_render(REPO / "results/envmap/mitsuba", 128, 64)
    return run_fig8({"Sponza 64²": args.sponza, "Mitsuba 128²": rendered}, "Mitsuba 128²")


def main(argv: list[str] | None = None) -> int:
    return figure_main("fig8", __doc__, _arguments, _run, plot_fig8, REPO, argv)


if __name__ == "__main__":
    raise SystemExit(main())
