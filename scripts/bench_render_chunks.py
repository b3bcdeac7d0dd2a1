#!/usr/bin/env python
"""Render speed of a trained run against the chunk size (rays rendered at once), in one process.

Renders the same rays of the first held-out view (no jitter, no gradients) at each chunk size,
``--repeats`` times in turn so the machine load is shared alike, and prints samples per second
and the ratio to the first chunk size (``eval.chunk`` sets a run's; docs/real_capture.md).

    python scripts/bench_render_chunks.py --run runs/wwbottle_s2l2 --chunks 16384 4096 1024 256
"""

from __future__ import annotations

import argparse
import sys
import time

import torch

from nesp_s2l2.data.rays import SplitRays, split_views
from nesp_s2l2.train.runs import load_run


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("--run", required=True, help="nesp-train run folder")
    parser.add_argument("--chunks", nargs="+", type=int, default=[16384, 4096, 1024, 256])
    parser.add_argument("--rays", type=int, default=16384, help="rays of the view rendered")
    parser.add_argument("--repeats", type=int, default=2, help="rounds over the chunk sizes")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    if min(args.chunks) < 1 or args.rays < 1 or args.repeats < 1:
        print("bench_render_chunks: --chunks, --rays and --repeats must be >= 1", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    config, model, dataset = load_run(args.run, device="cpu")
    views = split_views(dataset, config.data.eval_split)
    if not views:
        print(f"bench_render_chunks: no {config.data.eval_split!r} views", file=sys.stderr)
        return 2
    rays = SplitRays([views[0]], name=views[0].name).index(slice(0, args.rays), targets=False)
    n = len(rays)
    seconds = {c: 0.0 for c in args.chunks}
    samples = {c: 0 for c in args.chunks}
    with torch.no_grad():
        for _ in range(args.repeats):
            for c in args.chunks:
                t0 = time.perf_counter()
                for i in range(0, n, c):
                    _, stats = model.render_linear(
                        rays.origins[i : i + c], rays.directions[i : i + c]
                    )
                    samples[c] += stats["samples"]
                seconds[c] += time.perf_counter() - t0
    first = samples[args.chunks[0]] / seconds[args.chunks[0]]
    print(f"view {views[0].name}, {n} rays, {args.threads} thread(s), {args.repeats} rounds")
    print("| chunk | samples / s | × the first |")
    print("|---:|---:|---:|")
    for c in args.chunks:
        rate = samples[c] / seconds[c]
        print(f"| {c} | {rate:,.0f} | {rate / first:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
