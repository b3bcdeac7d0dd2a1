#!/usr/bin/env python3
"""nesp-view's frame times on this machine: for each progressive level (about N² pixels at
the browser's aspect, default 16:9) the seconds from a camera pose to the finished panel
image (every run rendered by ``render_view``, then the panels laid out), at the poses of the
dataset's views; and at the dataset views themselves (nesp-render's image). Medians over the
poses after one untimed frame; the load average is printed with them, since a shared CPU
slows every number (docs/viewer.md, "Speed").

    python scripts/bench_viewer.py --run runs/rf_demo/s2l2 --run runs/rf_demo/duff
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import torch

from nesp_s2l2.train.runs import load_run
from nesp_s2l2.viewer.browser_camera import camera_view, level_size, nearest_view, view_pose
from nesp_s2l2.viewer.panels import ViewerRun, frame_image, render_runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", action="append", required=True, help="run folder (1 or 2)")
    parser.add_argument("--levels", type=int, nargs="+", default=[32, 64])
    parser.add_argument("--aspect", type=float, default=16 / 9)
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--poses", type=int, default=6, help="dataset poses timed")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    runs, dataset = [], None
    for run_dir in args.run:
        _, model, dataset = load_run(run_dir, "cpu", dataset)
        runs.append(ViewerRun(Path(run_dir).name, model, dataset))
    views = [v for s in sorted(dataset.splits) for v in dataset.splits[s]][: args.poses]
    scored = [v for v in views if v.stokes is not None]

    def frame(view) -> float:
        start = time.perf_counter()
        rendered = render_runs(runs, view)
        rotation, position, _ = view_pose(view)
        gt = scored[nearest_view(scored, rotation, position)] if scored else None
        frame_image(rendered, gt, seam=True)
        return time.perf_counter() - start

    frame(views[0])  # untimed: first-call set-up
    load = os.getloadavg()[0]
    print(
        f"{len(runs)} run(s), {args.threads} thread(s), load average {load:.1f} "
        f"on {os.cpu_count()} CPUs"
    )
    for n in args.levels:
        times = []
        for v in views:
            rotation, position, fov_y = view_pose(v)
            w, h = level_size(n, args.aspect)
            times.append(frame(camera_view(rotation, position, fov_y, w, h)))
        print(
            f"level {n}: {w}x{h} px, median {statistics.median(times):.3f} s "
            f"(min {min(times):.3f}, max {max(times):.3f})"
        )
    times = [frame(v) for v in views]
    print(
        f"dataset views ({views[0].width}x{views[0].height} px): median "
        f"{statistics.median(times):.3f} s"
    )
    print(f"load average now {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
