#!/usr/bin/env python
"""Time breakdown of one training step of an experiment config (torch.profiler, one thread;
:func:`nesp_s2l2.experiments.step_profile.profile_training_step`): the phases of a step, the
operators with the most self time, and the pipeline ÷ bare-network samples/s ratio. Writes a
markdown report.

    python scripts/profile_step.py --config configs/experiments/demo.yaml --out results/profile.md
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nesp_s2l2.experiments.step_profile import profile_training_step
from nesp_s2l2.io.atomic import write_text_atomic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/experiments/demo.yaml")
    parser.add_argument("--out", required=True, help="markdown report")
    parser.add_argument("--warmup", type=int, default=400, help="untimed steps first")
    parser.add_argument("--steps", type=int, default=48, help="profiled steps")
    parser.add_argument("--title", default="")
    parser.add_argument("overrides", nargs="*", metavar="key.sub=value")
    args = parser.parse_args()
    report = profile_training_step(args.config, args.overrides, args.warmup, args.steps, args.title)
    write_text_atomic(Path(args.out), report)
    print(report, end="")


if __name__ == "__main__":
    main()
