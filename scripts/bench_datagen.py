"""Benchmark nesp-datagen rendering: seconds per view and samples/s, scalar vs LLVM.

For each variant and resolution the scene is loaded once, one warm-up view is rendered (the
LLVM variant JIT-compiles its kernels there; reported as ``first_view_s``), then ``--views``
views of the config's train cameras are timed. Samples/s = W · H · spp / (seconds per view).
The two cores of the dev machine are shared: compare the ratio within one run, not absolute
numbers across runs.

    python scripts/bench_datagen.py --config singularity --res 64 128 --spp 64 --views 4

Prints a Markdown table and writes ``results/bench_datagen.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from nesp_s2l2.io.atomic import write_json_atomic

ROOT = Path(__file__).resolve().parents[1]

VARIANTS = {"scalar": "scalar_spectral_polarized", "llvm": "llvm_ad_spectral_polarized"}


def bench_one(config: str, variant: str, res: int, spp: int, views: int) -> dict:
    """Run in THIS process: load once, warm up, time ``views`` renders."""
    from data_gen.cameras import euler_xyz_matrix, place_cameras
    from data_gen.cli import resolve_config
    from data_gen.config import load_config
    from data_gen.flags import apply_overrides
    from data_gen.render import ViewRenderer
    from data_gen.variant import choose_variant

    cfg = apply_overrides(load_config(resolve_config(config)), res=res, spp=spp)
    name, llvm = choose_variant(variant)
    rot = euler_xyz_matrix(cfg.world_pose.euler_xyz_deg)
    cams = [c for c in place_cameras(cfg.cameras, rot) if c.split == "train"]
    width, height = cfg.render.width, cfg.render.height or cfg.render.width
    t0 = time.perf_counter()
    renderer = ViewRenderer(cfg, width, height, spp, name, rot, cams[0].c2w)
    load_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    renderer.render(cams[0].c2w, seed=0)
    first_s = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(views):
        renderer.render(cams[(i + 1) % len(cams)].c2w, seed=i + 1)
    per_view = (time.perf_counter() - t0) / views
    cpu_per_view = (time.process_time() - c0) / views
    return {
        "config": config,
        "variant": name,
        "libllvm": llvm,
        "width": width,
        "height": height,
        "spp": spp,
        "views": views,
        "load_s": load_s,
        "first_view_s": first_s,
        "seconds_per_view": per_view,
        "cpu_seconds_per_view": cpu_per_view,
        "samples_per_second": width * height * spp / per_view,
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg()[0],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="singularity", help="preset name or YAML path")
    parser.add_argument("--res", type=int, nargs="+", default=[64, 128], help="image widths")
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--views", type=int, default=4, help="timed views per setting")
    parser.add_argument(
        "--variants", nargs="+", default=["scalar", "llvm"], choices=sorted(VARIANTS)
    )
    parser.add_argument("--out", default=str(ROOT / "results" / "bench_datagen.json"))
    parser.add_argument("--one", help=argparse.SUPPRESS)  # internal: variant,res in-process
    args = parser.parse_args(argv)

    if args.one:
        variant, res = args.one.split(",")
        print(json.dumps(bench_one(args.config, VARIANTS[variant], int(res), args.spp, args.views)))
        return 0

    rows = []
    for res in args.res:  # variants back to back per resolution: similar machine load
        for variant in args.variants:
            # one subprocess per setting: a fresh Mitsuba, no cross-variant state
            cmd = [
                sys.executable,
                __file__,
                "--config",
                args.config,
                "--spp",
                str(args.spp),
                "--views",
                str(args.views),
                "--one",
                f"{variant},{res}",
            ]
            proc = subprocess.run(
                cmd, capture_output=True, text=True, cwd=ROOT, env=dict(os.environ)
            )
            if proc.returncode != 0:
                print(f"{variant} {res}: failed\n{proc.stderr[-2000:]}", file=sys.stderr)
                continue
            row = json.loads(proc.stdout.strip().splitlines()[-1])
            rows.append(row)
            print(
                f"{variant:6s} {res:4d}^2: {row['seconds_per_view']:.3f} s/view "
                f"({row['samples_per_second'] / 1e6:.2f} M samples/s, first view "
                f"{row['first_view_s']:.2f} s)",
                file=sys.stderr,
            )
    scalar = {r["width"]: r for r in rows if r["variant"].startswith("scalar")}
    print(
        "\n| variant | resolution | spp | s / view | CPU s / view | M samples / s "
        "| first view (s) | speed-up vs scalar (wall, CPU) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        base = scalar.get(r["width"])
        speed = (
            f"{base['seconds_per_view'] / r['seconds_per_view']:.1f}x, "
            f"{base['cpu_seconds_per_view'] / r['cpu_seconds_per_view']:.1f}x"
            if base
            else "-"
        )
        print(
            f"| {r['variant']} | {r['width']}x{r['height']} | {r['spp']} "
            f"| {r['seconds_per_view']:.3f} | {r['cpu_seconds_per_view']:.3f} "
            f"| {r['samples_per_second'] / 1e6:.2f} | {r['first_view_s']:.2f} | {speed} |"
        )
    write_json_atomic(args.out, rows, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
