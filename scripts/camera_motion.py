#!/usr/bin/env python3
"""Camera motion and the Duff seam (paper Fig. 14): the seam stays fixed in the image when
the camera translates and turns with it when the camera rolls; S2L2 shows none.

Takes trained runs (--run-duff, --run-s2l2; nesp-train run folders) or trains both heads on
--experiment for --train-seconds each into <out>/runs/<head> (reused when repeated). From
the first test view it renders novel cameras through the radiance-field renderer: the view
itself, translated up/down (world z) and sideways (camera right), and rolled by 15° and 30°.
Per render it measures, on the prediction alone: the jump score J at the world horizon
(pixels whose ray crosses d_z = 0), the row of the largest mean vertical (s1, s2) step
against the horizon row, the content's row (opacity centroid), and the angle of the line
through each column's largest step against the projected horizon's angle.

The logic lives in :mod:`nesp_s2l2.experiments.camera_motion`. Writes camera_motion.md /
.json and camera_motion.png (s1 and step maps, horizon dashed).

    python scripts/camera_motion.py --out results/camera_motion
    python scripts/camera_motion.py --out results/camera_motion --run-duff runs/demo_duff \
        --run-s2l2 runs/demo_s2l2
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from nesp_s2l2.experiments.camera_motion import QUICK_OVERRIDES, run_camera_motion, train_heads


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--out", default="results/camera_motion", help="output folder")
    p.add_argument("--run-duff", help="trained Duff run folder (default: train one)")
    p.add_argument("--run-s2l2", help="trained S2L2 run folder (default: train one)")
    p.add_argument(
        "--experiment",
        default="configs/experiments/demo.yaml",
        help="experiment config to train with when no runs are given",
    )
    p.add_argument("--train-seconds", type=float, default=90.0, help="budget per head")
    p.add_argument(
        "--quick", action="store_true", help="train on the tiny dataset preset for 20 s per head"
    )
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    extra = [f"train.threads={args.threads}"]
    seconds = args.train_seconds
    if args.quick:
        extra += list(QUICK_OVERRIDES)
        seconds = min(seconds, 20.0)
    runs = {"duff": args.run_duff, "s2l2": args.run_s2l2}
    missing = [h for h, r in runs.items() if r is None]
    runs.update(train_heads(args.experiment, missing, out, seconds, extra))
    print(run_camera_motion(runs, out))
    print(f"[camera_motion] wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
