#!/usr/bin/env python
"""Monte-Carlo noise of one test view per sampler and spp (docs/datagen.md, "Samplers").

Renders the view twice with different seeds; the noise variance per pixel is half the mean
squared difference of the two renders (per Stokes component, over pixels and colours), and
the noise cap of the s0 PSNR is −10 log10 of the s0 variance (a perfect field scored against
one such render). CPU seconds are this process's, so the cost per sample can be compared
under load.

    python scripts/render_noise.py --spp 64 256 --samplers multijitter
    python scripts/render_noise.py --spp 128 1024 --samplers independent
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from data_gen.cameras import euler_xyz_matrix, place_cameras
from data_gen.config import ConfigError, load_dataset_config
from data_gen.render import ViewRenderer
from data_gen.variant import choose_variant


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--config", default="configs/data/singularity.yaml", help="scene YAML")
    parser.add_argument("--spp", type=int, nargs="+", default=[64, 256], help="sample counts")
    parser.add_argument(
        "--samplers", nargs="+", default=["independent", "multijitter"], help="render.sampler"
    )
    parser.add_argument("--view", type=int, default=0, help="index of the test view")
    args = parser.parse_args(argv)
    print("| sampler | spp | s0 noise variance | s1 | s2 | noise cap of s0 PSNR | CPU s / render |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for sampler in args.samplers:
        try:  # the config checks every sample count (multijitter: squares only)
            for spp in args.spp:
                overrides = [f"render.sampler={sampler}", f"render.spp={spp}"]
                cfg = load_dataset_config(args.config, overrides)
        except ConfigError as err:
            print(f"render_noise: error: {err}", file=sys.stderr)
            return 2
        rotation = euler_xyz_matrix(cfg.world_pose.euler_xyz_deg)
        cameras = place_cameras(cfg.cameras, rotation, seed=cfg.render.seed)
        view = [c for c in cameras if c.split == "test"][args.view]
        variant, _ = choose_variant(cfg.render.variant)
        width, height = cfg.render.width, cfg.render.height or cfg.render.width
        renderer = ViewRenderer(cfg, width, height, cfg.render.spp, variant, rotation, view.c2w)
        for spp in args.spp:
            t0 = time.process_time()
            a = renderer.render(view.c2w, seed=11, spp=spp)
            b = renderer.render(view.c2w, seed=12, spp=spp)
            cpu = (time.process_time() - t0) / 2
            var = ((a - b) ** 2).mean(axis=(0, 1, 2)) / 2  # (4,) per Stokes component
            print(
                f"| {sampler} | {spp} | {var[0]:.1e} | {var[1]:.1e} | {var[2]:.1e} "
                f"| {-10 * np.log10(var[0]):.1f} dB | {cpu:.1f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
