"""Benchmark of ``nesp-datagen`` rendering: seconds per view and samples/s, scalar vs LLVM.

For each variant and resolution the scene is loaded once, one warm-up view is rendered (the
LLVM variant JIT-compiles its kernels there; reported as ``first_view_s``), then ``views``
views of the config's train cameras are timed (:func:`bench_one`, in a fresh process per
setting: :func:`bench_variants`). Samples/s = W · H · spp / (seconds per view). The two cores of
the dev machine are shared: compare the ratio within one run, not absolute numbers across runs.
``scripts/bench_datagen.py`` is its command line; :func:`markdown_table` is what it prints.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["VARIANTS", "bench_one", "bench_variants", "markdown_table"]

VARIANTS = {"scalar": "scalar_spectral_polarized", "llvm": "llvm_ad_spectral_polarized"}


def bench_one(config: str, variant: str, res: int, spp: int, views: int) -> dict:
    """Run in THIS process: load once, warm up, time ``views`` renders."""
    from data_gen.cameras import euler_xyz_matrix, place_cameras
    from data_gen.cli import resolve_config
    from data_gen.config import load_dataset_config
    from data_gen.flags import apply_flags
    from data_gen.render import ViewRenderer
    from data_gen.variant import choose_variant

    cfg = apply_flags(load_dataset_config(resolve_config(config)), res=res, spp=spp)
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


def bench_variants(
    config: str, resolutions: list[int], variants: list[str], spp: int, views: int, cwd: Path
) -> list[dict]:
    """:func:`bench_one` of every (resolution, variant) (names of :data:`VARIANTS`), each in a
    subprocess run in ``cwd`` (a fresh Mitsuba, no cross-variant state); a failed setting is
    reported on stderr and left out."""
    rows = []
    for res in resolutions:  # variants back to back per resolution: similar machine load
        for variant in variants:
            call = f"bench_one({config!r}, {VARIANTS[variant]!r}, {res}, {spp}, {views})"
            code = (
                f"import json; from data_gen.benchmark import bench_one; print(json.dumps({call}))"
            )
            proc = subprocess.run(
                [sys.executable, "-c", code],
                capture_output=True,
                text=True,
                cwd=cwd,
                env=dict(os.environ),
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
    return rows


def markdown_table(rows: list[dict]) -> str:
    """The rows as a table, with each row's speed-up over the scalar variant (wall, CPU)."""
    scalar = {r["width"]: r for r in rows if r["variant"].startswith("scalar")}
    lines = [
        "\n| variant | resolution | spp | s / view | CPU s / view | M samples / s "
        "| first view (s) | speed-up vs scalar (wall, CPU) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        base = scalar.get(r["width"])
        speed = (
            f"{base['seconds_per_view'] / r['seconds_per_view']:.1f}x, "
            f"{base['cpu_seconds_per_view'] / r['cpu_seconds_per_view']:.1f}x"
            if base
            else "-"
        )
        lines.append(
            f"| {r['variant']} | {r['width']}x{r['height']} | {r['spp']} "
            f"| {r['seconds_per_view']:.3f} | {r['cpu_seconds_per_view']:.3f} "
            f"| {r['samples_per_second'] / 1e6:.2f} | {r['first_view_s']:.2f} | {speed} |"
        )
    return "\n".join(lines)
