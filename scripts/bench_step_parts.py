#!/usr/bin/env python3
"""One-thread timings of the per-ray parts of a training step outside the network, and the
machine's matmul rate (to compare this CPU with others): the occupancy-grid refresh of
``sampler.grid_update_fraction`` of the cells, the trunk's density on 65 536 points (the bulk
of a refresh), and ``sample_rays`` of ``train.batch_rays`` rays with and without the grid, for
an untrained model of ``--config`` (docs/quality.md, "Throughput"), and each head's fused
compositing against the unfused chain. Times are means over ``--repeats`` calls after one
untimed call; compare them only within one run.

    python scripts/bench_step_parts.py --config configs/experiments/demo.yaml
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import torch

from nesp_s2l2.fields.heads import PolarHead, build_head
from nesp_s2l2.model.pipeline import build_model
from nesp_s2l2.render.samplers import sample_rays
from nesp_s2l2.train.config import load_config


def _ms(fn: Callable[[], object], repeats: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats * 1e3


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--config", default="configs/experiments/demo.yaml")
    p.add_argument("--repeats", type=int, default=10)
    args = p.parse_args(argv)
    cfg = load_config(args.config)
    a = torch.randn(4096, 4096)
    for threads in (2, 1):
        torch.set_num_threads(threads)
        seconds = _ms(lambda: a @ a, 3) / 1e3
        print(f"4096² matmul, {threads} thread(s): {2 * 4096**3 / seconds / 1e9:.0f} GFLOP/s")
    torch.set_num_threads(1)
    box = torch.tensor([[-2.5, -2.5, -0.05], [2.5, 2.5, 1.75]])  # the singularity scene's box
    model = build_model(cfg.model, cfg.sampler, box, 3)
    gen = torch.Generator().manual_seed(0)
    model.update_grid(gen, 1.0)  # every cell estimated once, as after the grid warm-up
    fraction = cfg.sampler.grid_update_fraction
    refresh = _ms(lambda: model.update_grid(gen, fraction), args.repeats)
    print(
        f"grid refresh ({fraction:g} of the cells): {refresh:.1f} ms, every "
        f"{cfg.sampler.grid_update_every} steps = {refresh / cfg.sampler.grid_update_every:.1f}"
        " ms per step"
    )
    points = torch.rand(65536, 3) * 2 - 1
    with torch.no_grad():
        print(
            f"trunk density on 65 536 points: {_ms(lambda: model.field.density(points), 5):.1f} ms"
        )
    n = cfg.train.batch_rays
    origins = torch.tensor([0.0, -4.0, 1.0]).expand(n, 3).contiguous()
    dirs = torch.nn.functional.normalize(
        torch.randn(n, 3, generator=gen) * 0.2 + torch.tensor([0.0, 1.0, 0.0]), dim=-1
    )
    s = cfg.sampler.num_samples
    with_grid = _ms(
        lambda: sample_rays(origins, dirs, model.aabb, s, model.grid, True, gen), args.repeats
    )
    without = _ms(lambda: sample_rays(origins, dirs, model.aabb, s, None, True, gen), args.repeats)
    print(
        f"sample_rays, {n} rays x {s} bins: {with_grid:.1f} ms with the grid, "
        f"{without:.1f} ms without"
    )
    _compositing(args.repeats)
    return 0


def _composite_step(composite, head, raw, z, w, ray_indices, rays, up) -> None:
    composite(head, raw, z, w, ray_indices, rays).backward(up)


def _compositing(repeats: int, samples: int = 14000, rays: int = 1024) -> None:
    """Forward + backward of each head's fused ``composite`` against the unfused chain it
    replaces (``PolarHead.composite``: ``linear``, then ``accumulate``), interleaved."""
    g = torch.Generator().manual_seed(1)
    ray_indices = torch.sort(torch.randint(rays, (samples,), generator=g))[0]
    z = torch.nn.functional.normalize(torch.randn(samples, 3, generator=g), dim=-1)
    for name in ("s2l2", "duff"):
        head = build_head(name, 3)
        raw = torch.randn(samples, head.num_outputs, generator=g).requires_grad_()
        w = torch.rand(samples, generator=g).requires_grad_()
        up = torch.randn(rays, head.num_linear, generator=g)
        ways = {"fused": type(head).composite, "unfused": PolarHead.composite}
        times = dict.fromkeys(ways, 0.0)
        for _ in range(repeats):
            for key, composite in ways.items():
                args = (composite, head, raw, z, w, ray_indices, rays, up)
                times[key] += _ms(lambda a=args: _composite_step(*a), 1)
        print(
            f"{name} compositing, {samples} samples, forward + backward: "
            f"{times['fused'] / repeats:.1f} ms fused, {times['unfused'] / repeats:.1f} ms unfused"
        )


if __name__ == "__main__":
    raise SystemExit(main())
