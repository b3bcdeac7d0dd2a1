#!/usr/bin/env python3
"""Interpolating a tabulated pBRDF near frame-field singularities (Application 1).

Tabulates a pBRDF on θφ node grids (normal tilted against world z), interpolates it in θφ
frames, in Duff frames and frame-free (with and without renormalization), and bins the
errors by distance from the singular sets (nesp_s2l2.experiments.mueller_interp).
``--evaluator mitsuba`` evaluates Mitsuba 3's BSDF (data_gen.mueller.bsdf_mueller);
``--evaluator analytic`` a pure-library Fresnel-lobe pBRDF.

    python scripts/mueller_interp.py --bsdf pplastic --wi pole
    python scripts/mueller_interp.py --bsdf roughconductor --wi plane --storage-bench

Writes results/mueller_interp/mueller_interp_<evaluator>_<bsdf>_<wi>.{json,md,png}; with
``--figure PATH`` the figure goes to PATH (e.g. docs/figures/mueller_interp_pplastic_pole.png).
"""

from __future__ import annotations

import argparse
from functools import partial

import numpy as np

from nesp_s2l2.experiments.mueller_interp import (
    StudySpec,
    regularized,
    run_study,
    storage_benchmark,
    summary_markdown,
    write_study,
)
from nesp_s2l2.mueller_table import analytic_pbrdf

MITSUBA_BSDFS = {
    "pplastic": {"type": "pplastic", "alpha": 0.3},
    "roughconductor": {"type": "roughconductor", "material": "Au", "alpha": 0.3},
}
ANALYTIC_BSDFS = {
    "pplastic": {"eta": 1.5, "roughness": 0.35, "diffuse": 0.2},
    "roughconductor": {"eta": complex(0.4, 2.5), "roughness": 0.3, "diffuse": 0.0},
}


def build_evaluator(evaluator: str, bsdf: str):
    """fn(wi, wo, frame_in, frame_out) → M (N, 4, 4), local directions (normal +z)."""
    if evaluator == "analytic":
        return partial(analytic_pbrdf, **ANALYTIC_BSDFS[bsdf])
    from data_gen.mueller import bsdf_mueller

    def fn(wi, wo, frame_in, frame_out):
        arrays = [np.asarray(a, dtype=np.float64) for a in (wi, wo, frame_in, frame_out)]
        return bsdf_mueller(MITSUBA_BSDFS[bsdf], *arrays)[0]

    return regularized(fn)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--bsdf", choices=sorted(MITSUBA_BSDFS), default="pplastic")
    parser.add_argument("--evaluator", choices=("mitsuba", "analytic"), default="mitsuba")
    parser.add_argument("--out", default="results/mueller_interp", help="(default: %(default)s)")
    parser.add_argument("--figure", default=None, help="figure path (default: in --out)")
    parser.add_argument("--tilt", type=float, default=40.0, help="normal tilt, deg (%(default)s)")
    parser.add_argument(
        "--wi",
        choices=("pole", "plane", "fixed"),
        default="pole",
        help="set-up (i)'s ω_i: "
        "specular lobe on the θφ pole, on the Duff seam, or θ 30° (default: %(default)s)",
    )
    parser.add_argument("--storage-bench", action="store_true", help="time compact vs full")
    args = parser.parse_args(argv)
    fn = build_evaluator(args.evaluator, args.bsdf)
    spec = StudySpec(tilt_deg=args.tilt, wi_mode=args.wi)
    label = f"{args.evaluator}_{args.bsdf}_{args.wi}"
    results = run_study(fn, spec)
    extra = {"replaced_non_finite_pairs": getattr(fn, "replaced", 0)}
    if args.storage_bench:
        extra["storage"] = storage_benchmark(fn)
    print(summary_markdown(results, spec, label))
    for kind, path in write_study(results, spec, args.out, label, args.figure, extra).items():
        print(f"wrote {kind}: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
