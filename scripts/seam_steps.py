#!/usr/bin/env python
"""The Duff seam against training steps, and the width of the Duff head's bend (docs/seam.md).

for s in 0 1 2 3 4; do nesp-s2l2 rf-demo --out runs/x4/seed$s train.seed=$s \\
    train.steps=16000 'train.snapshot_steps=[1000,2000,4000,8000,12000]'; done
for s in 0 1 2 3 4 5 6 7 8 9; do nesp-s2l2 rf-demo --out runs/x1/seed$s train.seed=$s; done
python scripts/seam_steps.py --long runs/x4/seed? --default runs/x1/seed? \\
    --figure docs/figures/seam_steps.png
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.experiments.seam_steps import (
    demo_curves,
    offset_profile,
    seam_steps_chart,
    steps_table,
)
from nesp_s2l2.io.atomic import atomic_path, write_json_atomic, write_text_atomic
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.runs import load_trained_model


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--long", nargs="+", required=True, help="rf-demo folders with step snapshots"
    )
    parser.add_argument(
        "--default", nargs="+", default=[], help="rf-demo folders at the shipped budget"
    )
    parser.add_argument("--config", default="configs/experiments/demo.yaml", help="the demo config")
    parser.add_argument("--out", default="results/seam_steps", help="folder for the table and JSON")
    parser.add_argument("--figure", default=None, help="also write the chart here")
    parser.add_argument(
        "--profile",
        nargs="*",
        default=[],
        help="Duff run folders whose error against the distance from the plane is measured",
    )
    args = parser.parse_args()
    config = load_config(args.config)
    dataset = prepare_dataset(config.data)
    try:
        long_runs = demo_curves(args.long, dataset)
        default_runs = demo_curves(args.default, dataset)
    except (FileNotFoundError, ValueError) as exc:
        print(f"seam_steps: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    profiles = {}
    views = dataset.splits[config.data.eval_split]
    for run in args.profile:
        run_config, model = load_trained_model(run, "cpu")
        label = f"{Path(run).parent.name} {run_config.model.head}, {run_config.train.steps} steps"
        profiles[label] = offset_profile(model, views, chunk=config.eval.chunk)
        print(f"{label}: seam-limit RMSE by probe offset (pixels): {profiles[label]}")
    write_json_atomic(
        out / "seam_steps.json", {"long": long_runs, "default": default_runs, "profiles": profiles}
    )
    table = steps_table({**long_runs, **default_runs})
    write_text_atomic(out / "seam_steps.md", table)
    print(table)
    chart = seam_steps_chart(
        long_runs, default_runs, out / "seam_steps.png", config.train.steps, profiles or None
    )
    if args.figure:
        Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(Path(args.figure)) as tmp:
            shutil.copyfile(chart, tmp)
    print(f"chart: {chart}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
