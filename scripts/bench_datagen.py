"""Benchmark nesp-datagen rendering: seconds per view and samples/s, scalar vs LLVM
(:mod:`data_gen.benchmark`: one warm-up view, then ``--views`` timed views per variant and
resolution, each setting in a fresh process). The two cores of the dev machine are shared:
compare the ratio within one run, not absolute numbers across runs.

    python scripts/bench_datagen.py --config singularity --res 64 128 --spp 64 --views 4

Prints a Markdown table and writes ``results/bench_datagen.json``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from data_gen.benchmark import VARIANTS, bench_variants, markdown_table
from nesp_s2l2.io.atomic import write_json_atomic

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="singularity", help="preset name or YAML path")
    parser.add_argument("--res", type=int, nargs="+", default=[64, 128], help="image widths")
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--views", type=int, default=4, help="timed views per setting")
    parser.add_argument(
        "--variants", nargs="+", default=["scalar", "llvm"], choices=sorted(VARIANTS)
    )
    parser.add_argument("--out", default=str(ROOT / "results" / "bench_datagen.json"))
    args = parser.parse_args(argv)
    rows = bench_variants(args.config, args.res, args.variants, args.spp, args.views, ROOT)
    print(markdown_table(rows))
    write_json_atomic(args.out, rows, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
