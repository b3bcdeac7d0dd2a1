#!/usr/bin/env python3
"""Where a trained run's s0 error sits: per test view, the share of the squared s0 error in the
worst 1 % and 5 % of pixels, and the mean s0 PSNR with and without the pixels whose ground-truth
s0 (any colour) exceeds ``--bright`` (glints). Reads the dataset's test EXRs and the run's
``render_test/<view>.exr`` (written by nesp-train / rf-demo).

    python scripts/error_concentration.py --data data/singularity --run runs/seed0/s2l2

(docs/history.md, "Where the error was": the lamp's glints in the first-pass scene.)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from nesp_s2l2.eval.metrics import psnr
from nesp_s2l2.io.exr import read_stokes_exr


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--data", required=True, help="dataset folder (its test/*.exr)")
    p.add_argument("--run", required=True, help="run folder (its render_test/*.exr)")
    p.add_argument("--bright", type=float, default=1.5, help="ground-truth s0 of a glint pixel")
    args = p.parse_args(argv)
    views = sorted(Path(args.data, "test").glob("*.exr"))
    if not views:
        raise SystemExit(f"--data: no test/*.exr under {args.data}")
    rows, all_psnr, dim_psnr = [], [], []
    for gt_path in views:
        pred_path = Path(args.run, "render_test", gt_path.name)
        if not pred_path.is_file():
            raise SystemExit(f"--run: {pred_path} is missing (render the test views first)")
        gt, pred = read_stokes_exr(gt_path), read_stokes_exr(pred_path)  # (H, W, C, 4)
        err = ((gt[..., 0] - pred[..., 0]) ** 2).mean(-1)  # (H, W), mean over colours
        worst = np.sort(err.ravel())[::-1]
        n = worst.size
        dim = gt[..., 0].max(-1) <= args.bright
        all_psnr.append(psnr(float(err.mean())))
        dim_psnr.append(psnr(float(err[dim].mean())))
        rows.append(
            {
                "view": gt_path.stem,
                "s0_psnr": all_psnr[-1],
                "worst_1pct_share": float(worst[: max(1, n // 100)].sum() / worst.sum()),
                "worst_5pct_share": float(worst[: max(1, n // 20)].sum() / worst.sum()),
                "bright_fraction": float(1.0 - dim.mean()),
                "max_gt_s0": float(gt[..., 0].max()),
            }
        )
    print("| view | s0 PSNR | worst 1 % share | worst 5 % share | bright px | max GT s0 |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['view']} | {r['s0_psnr']:.2f} | {r['worst_1pct_share']:.2f} | "
            f"{r['worst_5pct_share']:.2f} | {r['bright_fraction']:.4f} | {r['max_gt_s0']:.2f} |"
        )
    summary = {
        "mean_s0_psnr": float(np.mean(all_psnr)),
        f"mean_s0_psnr_without_gt_s0_above_{args.bright}": float(np.mean(dim_psnr)),
    }
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
