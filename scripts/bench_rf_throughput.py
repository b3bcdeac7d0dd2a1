#!/usr/bin/env python
"""Training throughput of a trained run's pipeline vs a bare copy of its network, in one process.

For each setting (batch size × nerfacc-style early stop on/off) it times training steps of the
full pipeline (sampling, occupancy grid, field, compositing, head, loss, Adam) and, right after,
steps of a bare copy of the network on as many random samples (plain torch, same module), and
prints samples/ray, both samples/s, their ratio and rays/s. Alternating the two in one process
keeps their machine load the same (the CPU may be shared).

    python scripts/bench_rf_throughput.py --run runs/rf_demo/s2l2 [--threads 1]
"""

from __future__ import annotations

import argparse
import time

import torch

from nesp_s2l2.data.rays import split_rays
from nesp_s2l2.model import adam
from nesp_s2l2.train.runs import load_run
from nesp_s2l2.train.throughput import BareMLP


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--batches", type=int, nargs="+", default=[1024, 4096])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    _, model, ds = load_run(args.run, device="cpu")
    model.train()
    rays = split_rays(ds, "train")
    opt = adam(model.parameters(), 1e-4)
    g = torch.Generator().manual_seed(0)
    probe = BareMLP(model.field, torch.device("cpu"))

    def step(batch: int) -> int:
        b = rays.index(torch.randint(len(rays), (batch,), generator=g))
        pred, stats = model(b.origins, b.directions, b.camera_frames, True, g)
        loss = model.loss(pred, b.stokes)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return stats["samples"]

    print("batch  early_stop  samples/ray  pipeline k/s  bare k/s  ratio  rays/s")
    for batch in args.batches:
        for eps in (0.0, 1e-4, 0.0, 1e-4):
            model.early_stop_eps = eps
            step(batch)
            t0 = time.perf_counter()
            n = sum(step(batch) for _ in range(args.steps))
            dt = time.perf_counter() - t0
            bare = probe.seconds(n / args.steps, 4) / 4 * args.steps
            print(
                f"{batch:5d}  {eps:10.0e}  {n / args.steps / batch:11.1f}  {n / dt / 1e3:12.0f}"
                f"  {n / bare / 1e3:8.0f}  {bare / dt:5.2f}  {args.steps * batch / dt:6.0f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
