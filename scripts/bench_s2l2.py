#!/usr/bin/env python3
"""Throughput of the S2L2 round trip (to_s2l2 + from_s2l2) against one rotate_stokes
(:mod:`nesp_s2l2.experiments.s2l2_cost`: interleaved rounds, the median per-round ratio;
goal: within 3×). Absolute timings on a shared CPU are not meaningful; the ratio is.

    python scripts/bench_s2l2.py --rays 1000000 --dtype float32
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from nesp_s2l2.experiments.s2l2_cost import benchmark, report
from nesp_s2l2.io.atomic import write_text_atomic


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--rays", type=int, default=1_000_000, help="rays (default: 10^6)")
    parser.add_argument(
        "--dtype", choices=("float32", "float64"), default="float32", help="(default: float32)"
    )
    parser.add_argument("--device", default="cpu", help="torch device (default: cpu)")
    parser.add_argument("--repeats", type=int, default=9, help="timed rounds (default: 9)")
    parser.add_argument(
        "--threads",
        type=int,
        help="torch CPU threads (default: torch's choice); 1 avoids thread-barrier stalls "
        "when other jobs load the machine",
    )
    parser.add_argument("--out", type=Path, help="also write bench_s2l2.md/.json into this folder")
    args = parser.parse_args(argv)
    if args.rays < 1 or args.repeats < 1:
        parser.error("--rays and --repeats must be positive")
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    dtype = getattr(torch, args.dtype)
    best = benchmark(args.rays, dtype, torch.device(args.device), args.repeats)
    text = report(best, args.rays, dtype, args.device)
    print(text)
    if args.out is not None:
        write_text_atomic(args.out / "bench_s2l2.md", text)
        payload = {"rays": args.rays, "dtype": args.dtype, "device": args.device, **best}
        write_text_atomic(args.out / "bench_s2l2.json", json.dumps(payload, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
