#!/usr/bin/env python
"""The noise ceiling of a real polarizer-angle capture and the PSNR of guesses that know no
geometry (docs/real_capture.md):

python scripts/real_capture_noise.py <wwbottle folder> --views 000 008 016 024 032 040 048 056
python scripts/real_capture_noise.py <wwbottle folder> --views 000 --baselines
python scripts/real_capture_noise.py <wwbottle folder> --views 000 008 016 024 --resolution 2 4 8
"""

from __future__ import annotations

import argparse
import json
import sys

from nesp_s2l2.data.formats import load_dataset
from nesp_s2l2.experiments.real_capture import (
    malus_noise_ceiling,
    resolution_ceiling,
    trivial_baselines,
)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("root", help="capture folder with I-00/ I-45/ I-90/ I-135/")
    parser.add_argument("--views", nargs="+", required=True, help="view names, e.g. 000 008")
    parser.add_argument(
        "--response", nargs="+", default=["srgb", "linear"], help="camera responses to undo"
    )
    parser.add_argument(
        "--baselines",
        action="store_true",
        help="also the held-out s0 PSNR of a constant, the mean training image and the nearest "
        "training view (the capture read by the angles reader: sRGB, every 8th view held out)",
    )
    parser.add_argument(
        "--resolution",
        nargs="+",
        type=int,
        default=None,
        metavar="D",
        help="also the s0 PSNR of each view box-filtered over D x D pixels and scaled back up "
        "(the first --response)",
    )
    args = parser.parse_args()
    try:
        out = {r: malus_noise_ceiling(args.root, args.views, r) for r in args.response}
        if args.baselines:
            out["baselines"] = trivial_baselines(load_dataset(args.root, format="angles"))
        if args.resolution:
            out["resolution"] = resolution_ceiling(
                args.root, args.views, args.resolution, args.response[0]
            )
    except (FileNotFoundError, ValueError) as exc:
        print(f"real_capture_noise: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
