#!/usr/bin/env python
"""Time to quality: s0 PSNR against training time for the default seam demo (S2L2 and Duff,
three seeds, side by side) and the NeSpoF-like preset, and the time-to-quality ratio
(docs/time_to_quality.md). On 2 cores: three pairs of runs at the demo's budget (120 s per
head, configs/experiments/demo.yaml; 10 min 9 s with their scoring when last measured), the
peer's 300 s beside one more S2L2 run, and the evaluation of every snapshot.

    python scripts/time_to_quality.py --out results/time_to_quality \
        --figure docs/figures/time_to_quality.png

Finished runs in --out are reused (--retrain trains them again).
"""

from __future__ import annotations

import argparse
import sys

from nesp_s2l2.experiments.time_to_quality import run_time_to_quality, summary_markdown


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--out", default="results/time_to_quality", help="output folder")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds")
    parser.add_argument("--no-peer", action="store_true", help="skip the NeSpoF-like preset")
    parser.add_argument("--jobs", type=int, default=2, help="runs trained at once")
    parser.add_argument("--figure", default=None, help="also write the chart here")
    parser.add_argument("--retrain", action="store_true", help="train even if a run exists")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("overrides", nargs="*", metavar="key.sub=value", help="for every run")
    args = parser.parse_args(argv)
    try:
        summary = run_time_to_quality(
            args.out,
            args.seeds,
            peer=not args.no_peer,
            jobs=args.jobs,
            retrain=args.retrain,
            progress=not args.no_progress,
            overrides=args.overrides,
            figure=args.figure,
        )
    except (ValueError, FileNotFoundError) as err:
        print(f"time_to_quality: error: {err}", file=sys.stderr)
        return 2
    print(summary_markdown(summary))
    print(f"[time-to-quality] {args.out}/time_to_quality.md, .json, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
