#!/usr/bin/env python3
"""Cost of frame-free Mueller matrices: M̃ r (12 × 12) against a 4 × 4 M with its two frame
rotations, per million direction pairs, side by side in one run; and the table memory.

    python scripts/bench_mueller.py --pairs 262144 --out results/mueller_cost

Writes ``cost.json`` and ``cost.md`` to ``--out`` (docs/mueller.md "Cost" quotes them).
Absolute times on a shared CPU move with the load; the per-round ratios are what to read.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from nesp_s2l2.experiments.mueller_cost import cost_markdown, cost_study
from nesp_s2l2.io.atomic import write_text_atomic


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--pairs", type=int, default=1 << 18, help="direction pairs per timing")
    parser.add_argument("--repeats", type=int, default=7, help="interleaved timing rounds")
    parser.add_argument("--dtypes", default="float32,float64", help="comma-separated dtypes")
    parser.add_argument("--device", default="cpu", help="torch device (cpu, cuda)")
    parser.add_argument(
        "--threads", type=int, default=None, help="torch threads (default: torch's)"
    )
    parser.add_argument(
        "--out", type=Path, default=Path("results/mueller_cost"), help="output folder"
    )
    args = parser.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    results = []
    for name in args.dtypes.split(","):
        dtype = getattr(torch, name.strip(), None)
        if not isinstance(dtype, torch.dtype) or not dtype.is_floating_point:
            parser.error(f"--dtypes: {name.strip()!r} is not a torch floating dtype")
        results.append(cost_study(args.pairs, dtype, args.device, args.repeats))
    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out / "cost.json", json.dumps(results, indent=2) + "\n")
    table = cost_markdown(results)
    write_text_atomic(args.out / "cost.md", table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
