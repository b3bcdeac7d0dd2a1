"""One process of the DDP tests (tests/train/test_ddp_equivalence.py).

Builds a :class:`nesp_s2l2.train.trainer.Trainer` on the analytic scene (under torchrun-style
``RANK`` / ``WORLD_SIZE`` / ``MASTER_*`` variables when ``--world 2``), then

1. takes ONE step on a fixed batch of rays — rank r uses its half —
  through the trainer's own (DDP-wrapped) network, with SGD so the new parameters depend on
  the averaged gradient alone, and saves the gradients and the parameters after the step
  (rank 0 only, ``result.pt``);
2. runs the model's grid schedule and two real ``Trainer.train_step`` calls (its own ray
   choice, jitter, loss and Adam step) and saves, per rank, the ray indices it drew, its
   losses and the parameters before and after (``trainer<rank>.pt``).
"""

from __future__ import annotations

import argparse
import os

import torch

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.train.config import config_from_dict
from nesp_s2l2.train.trainer import Trainer

CONFIG = {
    "name": "ddp_equivalence",
    "model": {
        "head": "s2l2",
        "pos_frequencies": 3,
        "dir_frequencies": 2,
        "width": 16,
        "depth": 2,
        "skip": 1,
        "view_width": 16,
        "background": True,
        "background_width": 16,
        "background_depth": 1,
    },
    "sampler": {"num_samples": 16, "occupancy": False},
    "train": {
        "steps": 1,
        "batch_rays": 64,
        "bare_mlp_every": 0,
        "threads": 1,
        "seed": 3,
        "device": "cpu",
        "max_seconds": None,  # step-based schedule: reproducible across runs
    },
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", required=True)
    parser.add_argument("--world", type=int, default=1)
    args = parser.parse_args()
    rank = int(os.environ.get("RANK", "0"))
    dataset = analytic_scene(size=8, train_azimuths=4)
    config = config_from_dict(CONFIG, "ddp_worker")
    trainer = Trainer(config, os.path.join(args.out, f"run{rank}"), dataset, progress=False)
    one_sgd_step(trainer, args.out, rank, args.world)
    trainer_steps(trainer, args.out, rank)
    if trainer.distributed:
        torch.distributed.barrier()
        torch.distributed.destroy_process_group()


def trainer_steps(trainer: Trainer, out: str, rank: int) -> None:
    drawn: list[torch.Tensor] = []
    index = trainer.rays.index

    def spy(idx):  # record the rays this rank draws, then index as before
        drawn.append(idx.clone())
        return index(idx)

    trainer.rays.index = spy
    before = {n: p.detach().clone() for n, p in trainer.model.named_parameters()}
    losses = []
    for step in range(2):
        trainer.model.before_train_step(step, trainer.grid_gen)
        losses.append(trainer.train_step())
        trainer.step += 1
    after = {n: p.detach().clone() for n, p in trainer.model.named_parameters()}
    result = {"drawn": drawn, "before": before, "after": after, "losses": losses}
    torch.save(result, os.path.join(out, f"trainer{rank}.pt"))


def one_sgd_step(trainer: Trainer, out: str, rank: int, world: int) -> None:
    rays = trainer.rays.index(torch.arange(0, len(trainer.rays), 3)[:64])
    half = len(rays) // world
    mine = rays.index(slice(rank * half, (rank + 1) * half))
    net = trainer.ddp if trainer.ddp is not None else trainer.model
    pred, _ = net(mine.origins, mine.directions, mine.camera_frames, False, None)
    loss = ((pred - mine.stokes) ** 2).mean()
    sgd = torch.optim.SGD(trainer.model.parameters(), lr=0.5)
    sgd.zero_grad()
    loss.backward()
    grads = {n: p.grad.clone() for n, p in trainer.model.named_parameters() if p.grad is not None}
    sgd.step()
    if rank == 0:
        params = {n: p.detach().clone() for n, p in trainer.model.named_parameters()}
        torch.save({"grads": grads, "params": params}, os.path.join(out, "result.pt"))


if __name__ == "__main__":
    main()
