#!/usr/bin/env python
"""The background field's share of a training step (docs/time_to_quality.md): CPU time per
step of a trained run's model continuing to train (one thread, 200 steps after 30 untimed),
and of the background field's forward and backward pass on one step's rays.

    python scripts/bench_background_cost.py results/time_to_quality/s2l2_seed0
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch

from nesp_s2l2.train.checkpoints import checkpoint_path, load_checkpoint
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.trainer import Trainer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", help="a finished run folder (with a background field)")
    parser.add_argument("--steps", type=int, default=200, help="timed steps")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = load_config(f"{args.run}/config.yaml")
    with tempfile.TemporaryDirectory() as scratch:
        trainer = Trainer(config, scratch, progress=False)
        state = load_checkpoint(checkpoint_path(args.run))
        trainer.model.load_state_dict(state["model"])
        trainer.step = int(state["step"])

        def step() -> None:
            trainer.model.before_train_step(trainer.step, trainer.grid_gen)
            trainer.train_step()
            trainer.step += 1

        for _ in range(30):
            step()
        t0 = time.process_time()
        for _ in range(args.steps):
            step()
        per_step = (time.process_time() - t0) / args.steps
    background = trainer.model.background
    z = torch.nn.functional.normalize(torch.randn(config.train.batch_rays, 3), dim=-1)
    for _ in range(10):
        background(z).sum().backward()
    t0 = time.process_time()
    for _ in range(args.steps):
        background(z).sum().backward()
    per_background = (time.process_time() - t0) / args.steps
    print(
        f"step {per_step * 1e3:.2f} ms CPU; background field forward + backward on "
        f"{config.train.batch_rays} rays {per_background * 1e3:.2f} ms "
        f"({100 * per_background / per_step:.1f} % of the step)"
    )


if __name__ == "__main__":
    main()
