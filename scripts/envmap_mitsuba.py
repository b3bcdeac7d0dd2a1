#!/usr/bin/env python3
"""Render the polarized cubemap and the seam-crossing views the env-map figures reuse.

The six 90° faces of a cubemap at the gallery scene's centre (inside a polarizing dome) and
four perspective views across its seams, with Mitsuba's stokes integrator
(data_gen.envmap_render). Cached: an existing cube or view file is kept.

    python scripts/envmap_mitsuba.py --res 64 --spp 128 --out results/envmap/mitsuba

writes cube_<res>_spp<spp>.exr (3×4 cross, S0.R … S3.B) and views4_<res>_spp<spp>.npz.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from data_gen.envmap_render import load_or_render
from nesp_s2l2.cli._args import positive_int

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--res", type=positive_int, default=64, help="cube face size (default: %(default)s)"
    )
    parser.add_argument(
        "--spp", type=positive_int, default=128, help="samples per pixel (default: %(default)s)"
    )
    parser.add_argument(
        "--out",
        default=str(REPO / "results/envmap/mitsuba"),
        help="cache folder (default: %(default)s)",
    )
    args = parser.parse_args(argv)
    cube, _, views = load_or_render(Path(args.out), args.res, args.spp)
    print(f"cube {cube.shape}, {len(views)} seam views in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
