#!/usr/bin/env python3
"""Interpolating a tabulated pBRDF near frame-field singularities (docs/mueller.md).

Tabulates a pBRDF on θφ node grids (normal tilted against world z), interpolates it in θφ
frames, in Duff frames and frame-free (with and without renormalization), and bins the
errors by distance from the singular sets (nesp_s2l2.experiments.mueller_interp).
``--evaluator mitsuba`` evaluates Mitsuba 3's BSDF (data_gen.mueller.mueller_function);
``--evaluator analytic`` a pure-library Fresnel-lobe pBRDF.

    python scripts/mueller_interp.py --bsdf pplastic --wi pole
    python scripts/mueller_interp.py --all --figures docs/figures   # the four of the docs

Writes results/mueller_interp/mueller_interp_<evaluator>_<bsdf>_<wi>.{json,md,png}; with
``--figures DIR`` the figures go to DIR/mueller_interp_<bsdf>_<wi>.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nesp_s2l2.experiments.mueller_interp import (
    ANALYTIC_BSDFS,
    StudySpec,
    analytic_evaluator,
    regularized,
    run_study,
    storage_benchmark,
    write_study,
)


def run(evaluator: str, bsdf: str, wi: str, args: argparse.Namespace) -> None:
    if evaluator == "analytic":
        fn = analytic_evaluator(bsdf)
    else:
        from data_gen.mueller import STUDY_BSDFS, mueller_function

        fn = regularized(mueller_function(STUDY_BSDFS[bsdf]))
    spec = StudySpec(tilt_deg=args.tilt, wi_mode=wi)
    label = f"{evaluator}_{bsdf}_{wi}"
    results = run_study(fn, spec)
    extra = {"replaced_non_finite_pairs": getattr(fn, "replaced", 0)}
    if args.storage_bench:
        extra["storage"] = storage_benchmark(fn)
    figure = (
        None if args.figures is None else Path(args.figures) / f"mueller_interp_{bsdf}_{wi}.png"
    )
    for kind, path in write_study(results, spec, args.out, label, figure, extra).items():
        print(f"{label}: wrote {kind}: {path}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--bsdf", choices=sorted(ANALYTIC_BSDFS), default="pplastic")
    p.add_argument("--evaluator", choices=("mitsuba", "analytic"), default="mitsuba")
    p.add_argument(
        "--wi",
        choices=("pole", "plane", "fixed"),
        default="pole",
        help="set-up (i)'s "
        "ω_i: the specular lobe on the θφ pole, on the Duff seam, or θ 30° (%(default)s)",
    )
    p.add_argument("--all", action="store_true", help="both BSDFs × pole and plane")
    p.add_argument("--out", default="results/mueller_interp", help="(default: %(default)s)")
    p.add_argument("--figures", default=None, help="figure folder (default: --out)")
    p.add_argument("--tilt", type=float, default=40.0, help="normal tilt, deg (%(default)s)")
    p.add_argument("--storage-bench", action="store_true", help="time compact vs full storage")
    args = p.parse_args(argv)
    combos = [(b, w) for b in sorted(ANALYTIC_BSDFS) for w in ("pole", "plane")]
    for bsdf, wi in combos if args.all else [(args.bsdf, args.wi)]:
        run(args.evaluator, bsdf, wi, args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
