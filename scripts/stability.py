#!/usr/bin/env python3
"""Numerical stability of every head where frame fields fail
(:mod:`nesp_s2l2.experiments.stability_report` lists the four parts: gradients at and near
the singular sets, continuity across them, float32 vs float64 training).

Writes to --out: stability.md (tables) and stability.json.

    python scripts/stability.py --out results/stability
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from nesp_s2l2.experiments.stability_report import nonfinite_s2l2_cases, stability_report
from nesp_s2l2.io.atomic import write_json_atomic, write_text_atomic


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--out", default="results/stability", help="output folder")
    p.add_argument("--steps", type=int, default=60, help="training steps of the f32/f64 check")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    report, text = stability_report(args.steps)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "stability.md", text)
    write_json_atomic(out / "stability.json", report)
    print(text)
    bad_s2l2 = nonfinite_s2l2_cases(report)
    print(f"[stability] S2L2 non-finite gradient cases: {len(bad_s2l2)}; wrote {out}")
    return 1 if bad_s2l2 else 0


if __name__ == "__main__":
    sys.exit(main())
