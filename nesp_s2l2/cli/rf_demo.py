"""``nesp-s2l2 rf-demo``: the radiance-field seam demo (:mod:`nesp_s2l2.experiments.seam_demo`)."""

from __future__ import annotations

import argparse
import sys

from nesp_s2l2.experiments.seam_demo import ALL_HEADS, DEFAULT_HEADS, run_rf_demo

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="nesp-s2l2 rf-demo",
        description=(
            "Seam demo of the polarimetric radiance field: generate the default dataset if "
            "missing (nesp-datagen), train the S2L2 and Duff heads, render the test views, "
            "print a side-by-side metrics table and save a figure."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--out", default="runs/rf_demo", help="output folder")
    parser.add_argument(
        "--config",
        default="configs/experiments/demo.yaml",
        help="experiment config (its data.root / data.generate pick the scene)",
    )
    parser.add_argument(
        "--heads",
        nargs="+",
        default=list(DEFAULT_HEADS),
        choices=list(ALL_HEADS),
    )
    parser.add_argument("--all-heads", action="store_true", help="all four heads")
    parser.add_argument("--retrain", action="store_true", help="train even if a run exists")
    parser.add_argument(
        "--view",
        type=int,
        default=None,
        help="test view shown in the figure (default: the horizontal view "
        "whose ground truth is most polarized where rays cross the horizon)",
    )
    parser.add_argument("--figure", help="also copy the figure here")
    parser.add_argument(
        "--jobs", type=int, default=2, help="heads trained at once (one CPU thread each when > 1)"
    )
    parser.add_argument(
        "--no-progress", action="store_true", help="no live progress bars while training"
    )
    parser.add_argument(
        "overrides",
        nargs="*",
        metavar="key.sub=value",
        help="config overrides for every head, e.g. train.max_seconds=120",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    heads = ALL_HEADS if args.all_heads else tuple(args.heads)
    try:
        run_rf_demo(
            args.out,
            args.config,
            heads,
            tuple(args.overrides),
            args.retrain,
            args.view,
            args.figure,
            args.jobs,
            not args.no_progress,
        )
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"nesp-s2l2 rf-demo: error: {exc}", file=sys.stderr)
        return 2
    return 0
