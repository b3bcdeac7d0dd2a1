#!/usr/bin/env python3
"""Regenerate the time-to-quality lever table (docs/time_to_quality.md, "The levers, measured").

Every lever of nesp_s2l2.experiments.levers is one run of the seam demo for ``--seconds`` of
CPU time (``train.clock=process``, one thread), two side by side; reruns reuse finished runs.

    python scripts/levers.py --out results/levers            # 24 runs, about 25 minutes
    python scripts/levers.py --out results/levers --only start,grid

Writes the runs and ``levers.md`` (the table) under ``--out``.
"""

from __future__ import annotations

import argparse

from nesp_s2l2.experiments.levers import run_levers


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", default="results/levers", help="(default: %(default)s)")
    parser.add_argument("--seconds", type=float, default=90.0, help="CPU seconds per run (90)")
    parser.add_argument("--parallel", type=int, default=2, help="runs at once (2)")
    parser.add_argument("--only", default=None, help="comma-separated lever names")
    parser.add_argument("--no-progress", action="store_true", help="no live progress bars")
    args = parser.parse_args(argv)
    only = args.only.split(",") if args.only else None
    try:
        path = run_levers(args.out, args.seconds, args.parallel, only, not args.no_progress)
    except ValueError as exc:
        parser.error(str(exc))
    print(path.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
