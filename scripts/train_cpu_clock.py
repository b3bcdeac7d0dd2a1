#!/usr/bin/env python
"""``nesp-train`` with the trainer's step timer on this process's CPU time instead of the wall
clock, for budget comparisons on a machine that other jobs share (docs/time_to_quality.md,
"The levers, measured"): a ``train.max_seconds`` budget then stays that many seconds of this
process's own computation. Same arguments as ``nesp-train``; use ``train.threads=1`` (the CPU
time of several threads adds up).

    python scripts/train_cpu_clock.py --config configs/experiments/demo.yaml --out runs/lever \
        --no-progress train.threads=1 train.max_seconds=90 train.batch_rays=512
"""

from __future__ import annotations

import sys
import time
import types

import nesp_s2l2.train.trainer as trainer_module
from nesp_s2l2.cli.train import main

if __name__ == "__main__":
    trainer_module.time = types.SimpleNamespace(perf_counter=time.process_time)
    sys.exit(main(sys.argv[1:]))
