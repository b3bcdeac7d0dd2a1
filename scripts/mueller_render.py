#!/usr/bin/env python3
"""Render a pplastic sphere with a tabulated pBRDF: frame-free vs frame-based tables.

A 40×40 camera sees a sphere of Mitsuba's ``pplastic`` (GGX α 0.25) under the Rayleigh sky,
direct light only. Stokes images (Mitsuba camera frame) are computed by a quadrature over
equirect environment directions with: the exact per-pair Mueller matrices
(data_gen.mueller.bsdf_mueller), the frame-free table (interpolated M̃, plain and
renormalized), and 4 × 4 tables in θφ and Duff frames (also with their storage frame field
tilted, so that its singular set crosses the hemisphere). Two environments:

- the unpolarized sky (s0 only), also rendered by Mitsuba's stokes integrator with two seeds
  (the reference and its noise floor); the render is cached under --cache;
- the polarized sky, referenced to the exact quadrature.

    python scripts/mueller_render.py --out results/mueller_render

writes results.json, results.md and images.npz under --out and the figure (--figure).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nesp_s2l2.cli._args import positive_int

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add = parser.add_argument
    add("--out", default=str(REPO / "results/mueller_render"), help="results folder (%(default)s)")
    add("--cache", default=None, help="Mitsuba render cache (default: <out>/cache)")
    add("--width", type=positive_int, default=40, help="image width = height (%(default)s)")
    add("--spp", type=positive_int, default=1024, help="Mitsuba samples per pixel (%(default)s)")
    add("--env-res", type=positive_int, default=32, help="quadrature equirect height (%(default)s)")
    add(
        "--mitsuba-env-res",
        type=positive_int,
        default=256,
        help="height of the envmap bitmap Mitsuba gets (%(default)s)",
    )
    add("--table-theta", type=positive_int, default=13, help="table θ nodes (%(default)s)")
    add("--table-phi", type=positive_int, default=48, help="table φ nodes (%(default)s)")
    add("--tilt-deg", type=float, default=45.0, help="tilt of the 'tilted' storage fields")
    add(
        "--figure",
        default=str(REPO / "docs/figures/mueller_render.png"),
        help="figure path, or 'none' (%(default)s)",
    )
    args = parser.parse_args(argv)
    from data_gen.mueller_render import run  # imports Mitsuba: after --help

    run(
        args.out,
        cache=args.cache,
        width=args.width,
        env_res=args.env_res,
        mitsuba_env_res=args.mitsuba_env_res,
        spp=args.spp,
        table_theta=args.table_theta,
        table_phi=args.table_phi,
        tilt_deg=args.tilt_deg,
        figure=None if args.figure == "none" else args.figure,
    )
    print((Path(args.out) / "results.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
