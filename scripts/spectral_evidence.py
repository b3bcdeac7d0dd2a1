#!/usr/bin/env python3
"""Spectral evidence (docs/spectral.md): on the 21-band seam scene, S2L2 and Duff fields
conditioned on the wavelength (model.spectral) side by side, held-out wavelengths (trained on
every other band), and λ-conditioned against band-as-channel fields at the same wall-clock
budget; DoP/AoLP spectra at a few pixels. Generates data/spectral_seam with nesp-datagen when
it is missing; trains 8 runs as nesp-train subprocesses, two at a time, one CPU thread each
(finished runs are reused). Writes <out>/summary.{md,json}, <out>/figures/*.png (copied to
--figures) and prints the tables.

    python scripts/spectral_evidence.py                                # results/spectral
    python scripts/spectral_evidence.py train.max_seconds=60 --out results/spectral_60
    python scripts/spectral_evidence.py --config configs/experiments/spectral_tiny.yaml \\
        --out results/spectral_tiny train.steps=30 train.max_seconds=null
"""

from __future__ import annotations

import argparse
import sys

from nesp_s2l2.experiments.spectral import run_spectral_evidence


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--out", default="results/spectral", help="output folder")
    p.add_argument(
        "--config", default="configs/experiments/spectral_seam.yaml", help="experiment config"
    )
    p.add_argument("--heads", default="s2l2,duff", help="comma-separated heads")
    p.add_argument("--jobs", type=int, default=2, help="runs trained side by side")
    p.add_argument("--figures", default=None, help="also copy the figures to this folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("overrides", nargs="*", help="key.sub=value config overrides (every run)")
    args = p.parse_args(argv)
    run_spectral_evidence(
        out=args.out,
        config=args.config,
        heads=tuple(h for h in args.heads.split(",") if h),
        overrides=tuple(args.overrides),
        jobs=args.jobs,
        progress=not args.no_progress,
        figure_dir=args.figures,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
