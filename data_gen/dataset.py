"""Generate a dataset folder: cameras → renders → EXRs, previews and transforms.json.

Output layout (``<out>/``)::

    transforms.json          Blender-style cameras + metadata; each frame has its "split"
    train/train_000.exr      one EXR per view: S0.R … S3.B (Mitsuba camera frame) + R, G, B
    train/train_000_raw.png  capture.kind dofp only: the simulated raw sensor mosaic
                             (16-bit, data_gen.capture; frames' "raw_file_path")
    val/…, test/…
    previews/<view>.png      s0 | DoP | AoLP | s1/s0 | s2/s0 (nesp_s2l2.viz.stokes_panel)
    dataset_config.yaml      the resolved config
    .nesp_datagen.json       manifest: fingerprints of the settings and source YAML
                             (data_gen.manifest)

With ``render.spectral`` (narrow-band rendering, :mod:`data_gen.spectral`) the Stokes images
are stored NeSpoF's way, one folder per band (named by its centre in nm)::

    450/train/train_000.exr  S0 S1 S2 S3 (one colour) of band 450 nm …
    previews/<view>.png      the panel of the CIE 1931 sRGB rendition of the bands

and transforms.json names the bands: ``"channels": ["450", …]``, ``"spectral": {"bands_nm",
"bandwidth_nm", "layout"}`` (frames' ``file_path`` is relative to each band folder).

Every file is written to a temporary name and renamed, so an interrupted run leaves only
complete views; ``resume=True`` re-renders just the missing ones (same settings required).

Re-capturing (``renders_from=<dataset>``): each view's clean Stokes image is read from the
EXRs of a dataset generated from the same settings (the capture aside) instead of being
rendered again, and only the capture is simulated (e.g. one render, several exposures). The
result is the same, byte for byte, as generating with that capture from scratch.

Sharding (``shard=(k, n)``, e.g. one process per core or per machine): process k renders the
views i with i % n == k into the same folder, skipping views already there (a shard is a
resume by construction). Whichever shard finds every view complete when it finishes writes
``transforms.json`` (all shards would write identical bytes, atomically).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from data_gen.cameras import PlacedCamera, euler_xyz_matrix, place_cameras
from data_gen.capture import capture_metadata, simulate_dofp
from data_gen.config import DatasetConfig
from data_gen.manifest import (
    renders_source_mismatch,
    resume_mismatch,
    settings_fingerprint,
    write_dataset_manifest,
)
from nesp_s2l2.data.spectral import band_name
from nesp_s2l2.io.atomic import write_text_atomic
from nesp_s2l2.io.exr import read_stokes_exr, write_stokes_exr
from nesp_s2l2.io.manifest import DATASET_MANIFEST
from nesp_s2l2.io.raw import write_raw_png
from nesp_s2l2.viz import save_stokes_panel

__all__ = [
    "GenerationResult",
    "generate",
    "MANIFEST",
    "OUTPUT_ENTRIES",
]

MANIFEST = DATASET_MANIFEST
OUTPUT_ENTRIES = (
    "transforms.json",
    "dataset_config.yaml",
    MANIFEST,
    "previews",
    "train",
    "val",
    "test",
)


@dataclass
class GenerationResult:
    out: Path
    variant: str
    views_total: int
    views_rendered: int
    seconds_total: float
    seconds_per_view: float
    samples_per_second: float
    width: int
    height: int
    spp: int
    scene_bbox: list[list[float]] = field(default_factory=list)
    complete: bool = True  # every view present and transforms.json written


def _prepare_out(out: Path, cfg: DatasetConfig, overwrite: bool, resume: bool) -> None:
    if overwrite and resume:
        raise ValueError("--overwrite and --resume exclude each other")
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if resume:
            reason = resume_mismatch(out, cfg)
            if reason is not None:
                raise ValueError(f"--resume: {reason}")
        elif overwrite:
            for name in (*OUTPUT_ENTRIES, *_band_folders(out)):
                target = out / name
                if target.is_dir():
                    shutil.rmtree(target)
                elif target.exists():
                    target.unlink()
        else:
            raise ValueError(
                f"--out: {out} is not empty; pass --overwrite to replace it or --resume to "
                "finish an interrupted run"
            )
    out.mkdir(parents=True, exist_ok=True)


def _band_folders(out: Path) -> list[str]:
    """Names of the wavelength-band folders of a spectral dataset in ``out``."""
    names = []
    for p in out.iterdir():
        try:
            float(p.name)
        except ValueError:
            continue
        if p.is_dir():
            names.append(p.name)
    return names


def _view_files(out: Path, split: str, name: str, bands: list[str] | None) -> list[Path]:
    """The Stokes EXR(s) of one view: ``<split>/<name>.exr``, or one per band folder."""
    rel = Path(split) / f"{name}.exr"
    return [out / rel] if bands is None else [out / b / rel for b in bands]


def _view_names(cameras: list[PlacedCamera]) -> list[str]:
    counters: dict[str, int] = {}
    names = []
    for cam in cameras:
        i = counters.get(cam.split, 0)
        counters[cam.split] = i + 1
        names.append(f"{cam.split}_{i:03d}")
    return names


def generate(
    cfg: DatasetConfig,
    out: str | os.PathLike,
    *,
    overwrite: bool = False,
    resume: bool = False,
    previews: bool = True,
    progress: bool = True,
    shard: tuple[int, int] | None = None,
    renders_from: str | os.PathLike | None = None,
    source_fingerprint: str | None = None,
) -> GenerationResult:
    """Render every camera of ``cfg`` into ``out`` (see the module docstring for the layout).

    The Mitsuba variant is chosen by :func:`data_gen.variant.choose_variant` from
    ``cfg.render.variant`` before Mitsuba is first imported. ``shard=(k, n)`` renders only
    the views i with i % n == k (implies ``resume``; ``overwrite`` is refused, since shards
    started together would delete each other's views). ``renders_from`` reads the clean
    renders from that dataset instead of rendering (see the module docstring).
    ``source_fingerprint``: :func:`nesp_s2l2.io.manifest.source_fingerprint` of the YAML and
    overrides ``cfg`` was read from, recorded in the manifest (nesp-train compares it).
    """
    from data_gen.render import COLOURS, ViewRenderer
    from data_gen.spectral import rgb_stokes_preview
    from data_gen.variant import choose_variant

    out = Path(out)
    if shard is not None:
        k, n = shard
        if n < 1 or not 0 <= k < n:
            raise ValueError(f"shard: need 0 <= k < n, got {shard}")
        if overwrite:
            raise ValueError(
                "--overwrite cannot be combined with --shard: empty the folder first "
                "(shards started together would delete each other's views)"
            )
        resume = True
    if renders_from is not None:
        renders_from = Path(renders_from)
        reason = renders_source_mismatch(renders_from, out, cfg)
        if reason is not None:
            raise ValueError(f"--renders-from: {reason}")
    _prepare_out(out, cfg, overwrite, resume)
    width = int(cfg.render.width)
    height = int(cfg.render.height or cfg.render.width)
    spp = int(cfg.render.spp)
    dofp = cfg.capture.kind == "dofp"
    problem = cfg.capture.size_problem(width, height)
    if problem:
        raise ValueError(f"{cfg.source}: capture: {problem}")
    world_rotation = euler_xyz_matrix(cfg.world_pose.euler_xyz_deg)
    cameras = place_cameras(cfg.cameras, world_rotation, seed=cfg.render.seed)
    names = _view_names(cameras)
    variant, llvm_path = choose_variant(cfg.render.variant)

    write_dataset_manifest(out, cfg, source_fingerprint)
    # The resolved config in the YAML form nesp-datagen reads (it regenerates this dataset).
    write_text_atomic(
        out / "dataset_config.yaml", yaml.safe_dump(cfg.to_yaml_dict(), sort_keys=False)
    )
    spectral = cfg.render.spectral
    bands = None if spectral is None else [band_name(b) for b in spectral.bands_nm]
    for split in {c.split for c in cameras}:
        for folder in [out] if bands is None else [out / b for b in bands]:
            (folder / split).mkdir(parents=True, exist_ok=True)
    if previews:
        (out / "previews").mkdir(exist_ok=True)

    todo = [
        i
        for i, (cam, name) in enumerate(zip(cameras, names, strict=True))
        if not (resume and all(p.is_file() for p in _view_files(out, cam.split, name, bands)))
        and (shard is None or i % shard[1] == shard[0])
    ]
    t_load = time.perf_counter()
    renderer = ViewRenderer(cfg, width, height, spp, variant, world_rotation, cameras[0].c2w)
    load_seconds = time.perf_counter() - t_load

    render_seconds = 0.0
    iterator: Any = todo
    if progress:
        from tqdm import tqdm

        iterator = tqdm(todo, desc=f"{cfg.name} [{variant}]", unit="view")
    for i in iterator:
        cam, name = cameras[i], names[i]
        t0 = time.perf_counter()
        if renders_from is None:
            stokes = renderer.render(cam.c2w, seed=cfg.render.seed * 100003 + i, spp=cam.spp)
        else:
            files = _view_files(renders_from, cam.split, name, bands)
            stokes = np.concatenate(
                [read_stokes_exr(f, COLOURS if bands is None else [""]) for f in files], axis=2
            )
        render_seconds += time.perf_counter() - t0
        if bands is not None:
            for j, path in enumerate(_view_files(out, cam.split, name, bands)):
                write_stokes_exr(path, stokes[:, :, j : j + 1], [""])
            if previews:
                save_stokes_panel(
                    out / "previews" / f"{name}.png",
                    rgb_stokes_preview(stokes, spectral.bands_nm),
                    upscale=max(1, 128 // height),
                )
            continue
        if dofp:  # before the EXR: a view counts as done (resume) once its EXR exists
            rng = np.random.default_rng([cfg.capture.seed, i])
            raw, _ = simulate_dofp(stokes, cfg.capture, rng)
            write_raw_png(out / cam.split / f"{name}_raw.png", raw, cfg.capture.bits)
        write_stokes_exr(
            out / cam.split / f"{name}.exr",
            stokes,
            COLOURS,
            extra={c: stokes[:, :, j, 0] for j, c in enumerate(COLOURS)},
        )
        if previews:
            save_stokes_panel(
                out / "previews" / f"{name}.png", stokes, upscale=max(1, 128 // height)
            )

    bbox = renderer.scene_bbox
    fov_x = math.radians(cfg.render.fov_deg)
    frames = [
        {
            "file_path": f"{cam.split}/{name}.exr",
            "split": cam.split,
            "transform_matrix": cam.c2w.tolist(),
            "azimuth_deg": round(cam.azimuth_deg, 6),
            "elevation_deg": round(cam.elevation_deg, 6),
            "seed": cfg.render.seed * 100003 + i,
            **({"raw_file_path": f"{cam.split}/{name}_raw.png"} if dofp else {}),
            "spp": cam.spp or spp,
        }
        for i, (cam, name) in enumerate(zip(cameras, names, strict=True))
    ]
    transforms = {
        "camera_angle_x": fov_x,
        "w": width,
        "h": height,
        "fl_x": 0.5 * width / math.tan(0.5 * fov_x),
        "fl_y": 0.5 * width / math.tan(0.5 * fov_x),
        "cx": 0.5 * width,
        "cy": 0.5 * height,
        "camera_convention": "opengl",
        "stokes_frame": "mitsuba_camera",
        "channels": renderer.channels,
        **(
            {}
            if spectral is None
            else {
                "spectral": {
                    "bands_nm": [float(b) for b in spectral.bands_nm],
                    "bandwidth_nm": float(spectral.bandwidth_nm),
                    "sensitivity": "box",
                    "layout": "<band_nm>/<file_path> (one folder per band, NeSpoF)",
                    "integrator": f"band_stokes(path, max_depth={cfg.render.max_depth})",
                    "preview": "CIE 1931 at the band centres -> linear sRGB",
                }
            }
        ),
        "capture": capture_metadata(cfg.capture) if dofp else {"kind": cfg.capture.kind},
        "scene": cfg.name,
        "description": cfg.description,
        "scene_bbox": np.asarray(bbox).tolist(),
        "world_pose": {
            "euler_xyz_deg": list(cfg.world_pose.euler_xyz_deg),
            "rotation": world_rotation.tolist(),
        },
        "camera_target": (world_rotation @ np.asarray(cfg.cameras.target)).tolist(),
        "world_up": (world_rotation @ np.asarray(cfg.cameras.up)).tolist(),
        "mitsuba": {
            "variant": variant,
            "version": renderer.mitsuba_version,
            "integrator": f"stokes(path, max_depth={cfg.render.max_depth})",
            "rfilter": "box",
            "libllvm": llvm_path,
        },
        "spp": spp,
        "seed": cfg.render.seed,
        "fingerprint": settings_fingerprint(cfg),
        "splits": {s: sum(c.split == s for c in cameras) for s in ("train", "val", "test")},
        "frames": frames,
    }
    complete = all(
        p.is_file()
        for cam, name in zip(cameras, names, strict=True)
        for p in _view_files(out, cam.split, name, bands)
    )
    if complete:
        write_text_atomic(out / "transforms.json", json.dumps(transforms, indent=1))
    n = len(todo)
    per_view = render_seconds / n if n else 0.0
    result = GenerationResult(
        out=out,
        variant=variant,
        views_total=len(cameras),
        views_rendered=n,
        seconds_total=render_seconds + load_seconds,
        seconds_per_view=per_view,
        samples_per_second=(width * height * spp / per_view) if per_view > 0 else 0.0,
        width=width,
        height=height,
        spp=spp,
        scene_bbox=np.asarray(bbox).tolist(),
        complete=complete,
    )
    return result
