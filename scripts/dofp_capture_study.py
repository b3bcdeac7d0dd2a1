#!/usr/bin/env python
"""Train the S2L2 and Duff heads through the simulated DoFP camera (the capture
and exposure evidence of docs/cameras.md; nesp_s2l2.experiments.dofp_capture):

    python scripts/dofp_capture_study.py                     # full runs + exposure sweep
    python scripts/dofp_capture_study.py --no-sweep          # only the full-budget runs
    python scripts/dofp_capture_study.py --sweep-seconds 60 --exposures 0.01,0.1,1
    python scripts/dofp_capture_study.py --sweep-override train.batch_rays=1024  # ...

Renders the seam scene once (data/singularity), captures it at each exposure
(data/singularity_dofp_e<exposure>), trains each head on perfect mono Stokes and on the raw
capture (two single-thread nesp-train runs side by side; finished runs are reused), prints
and writes the table (<out>/summary.md), the s1/s2 RMSE-against-exposure chart and the seam
figure of the DoFP-trained heads (also copied to docs/figures/).
"""

from __future__ import annotations

import argparse
import sys

from nesp_s2l2.experiments.dofp_capture import (
    REALISTIC_EXPOSURE,
    SWEEP_EXPOSURES,
    SWEEP_OVERRIDES,
    run_dofp_study,
)


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, got {text!r}"
        ) from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("--out", default="runs/dofp_study", help="study folder")
    parser.add_argument("--config", default="configs/experiments/demo.yaml")
    parser.add_argument("--data-config", default="configs/data/singularity.yaml")
    parser.add_argument("--clean-root", default="data/singularity", help="clean renders")
    add = parser.add_argument
    add("--capture-root", default="data/singularity_dofp", help="captures: <this>_e<exposure>")
    parser.add_argument("--heads", default="s2l2,duff", help="heads, comma-separated")
    parser.add_argument("--exposure", type=float, default=REALISTIC_EXPOSURE, help="full runs")
    add("--exposures", type=_floats, default=SWEEP_EXPOSURES, help="sweep exposures, a,b,...")
    parser.add_argument("--sweep-seconds", type=float, default=90.0, help="per sweep run")
    sweep_default = " ".join(SWEEP_OVERRIDES)
    add("--sweep-override", action="append", metavar="KEY=VALUE",
        help=f"override of the sweep runs only (repeatable; default: {sweep_default})")  # fmt: skip
    parser.add_argument("--no-full", action="store_true", help="skip the full-budget runs")
    parser.add_argument("--no-sweep", action="store_true", help="skip the exposure sweep")
    parser.add_argument("--jobs", type=int, default=2, help="runs side by side (CUDA: 1)")
    parser.add_argument("--figure", default="docs/figures/dofp_exposure.png")
    parser.add_argument("--seam-figure", default="docs/figures/dofp_seam.png")
    parser.add_argument("overrides", nargs="*", help="key=value overrides of --config")
    args = parser.parse_args(argv)
    try:
        run_dofp_study(
            out=args.out,
            config=args.config,
            data_config=args.data_config,
            clean_root=args.clean_root,
            capture_root=args.capture_root,
            heads=tuple(h for h in args.heads.split(",") if h),
            full_exposure=None if args.no_full else args.exposure,
            exposures=args.exposures,
            sweep_seconds=None if args.no_sweep else args.sweep_seconds,
            jobs=args.jobs,
            figure=None if args.no_sweep else args.figure,
            seam_figure_path=None if args.no_full else args.seam_figure,
            overrides=tuple(args.overrides),
            sweep_overrides=SWEEP_OVERRIDES
            if args.sweep_override is None
            else tuple(args.sweep_override),
        )
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"dofp_capture_study: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
