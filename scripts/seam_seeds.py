#!/usr/bin/env python
"""Mean ± std over training seeds of the seam demo, and its targets per seed (docs/quality.md).

for s in 0 1 2; do nesp-s2l2 rf-demo --out runs/seed$s train.seed=$s; done
python scripts/seam_seeds.py runs/seed0 runs/seed1 runs/seed2 --out results/seam_seeds.md
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from nesp_s2l2.experiments.seam_seeds import seed_table
from nesp_s2l2.io.atomic import write_text_atomic


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "runs",
        nargs="+",
        help="rf-demo output folders (with summary.json, or <head>/metrics.json per head)",
    )
    parser.add_argument("--out", default="results/seam_seeds.md", help="markdown table")
    args = parser.parse_args()
    runs = {}
    for folder in args.runs:
        path = Path(folder) / "summary.json"
        heads = sorted(Path(folder).glob("*/metrics.json"))
        if path.is_file():
            runs[Path(folder).name] = json.loads(path.read_text())
        elif heads:  # head runs without the demo's summary (e.g. one head trained alone)
            runs[Path(folder).name] = {p.parent.name: json.loads(p.read_text()) for p in heads}
        else:
            print(f"seam_seeds: {path}: missing (run nesp-s2l2 rf-demo first)", file=sys.stderr)
            return 2
    table = seed_table(runs)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(Path(args.out), table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
