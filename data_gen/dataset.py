"""Generate a dataset folder: cameras → renders → EXRs, previews and transforms.json.

Output layout (``<out>/``)::

    transforms.json          Blender-style cameras + metadata; each frame has its "split"
    train/train_000.exr      one EXR per view: S0.R … S3.B (Mitsuba camera frame) + R, G, B
    train/train_000_raw.png  capture.kind dofp only: the simulated raw sensor mosaic
                             (16-bit, data_gen.capture; frames' "raw_file_path")
    val/…, test/…
    previews/<view>.png      s0 | DoP | AoLP | s1/s0 | s2/s0 (nesp_s2l2.viz.stokes_panel)
    dataset_config.yaml      the resolved config
    .nesp_datagen.json       manifest: settings fingerprint (for --resume)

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

import hashlib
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
from data_gen.config import DatasetConfig, with_overrides
from nesp_s2l2.data.spectral import band_name
from nesp_s2l2.io.atomic import write_text_atomic
from nesp_s2l2.io.exr import read_stokes_exr, write_stokes_exr
from nesp_s2l2.io.raw import write_raw_png
from nesp_s2l2.viz import save_stokes_panel

__all__ = [
    "GenerationResult",
    "apply_overrides",
    "flag_overrides",
    "generate",
    "parse_shard",
    "MANIFEST",
    "OUTPUT_ENTRIES",
]

MANIFEST = ".nesp_datagen.json"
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


def flag_overrides(
    cfg: DatasetConfig,
    *,
    views: int | None = None,
    res: int | None = None,
    spp: int | None = None,
    seed: int | None = None,
    variant: str | None = None,
    world_pose: list[float] | None = None,
) -> list[str]:
    """The ``key.sub=value`` overrides that nesp-datagen's convenience flags stand for.

    ``views`` is the number of TRAIN views, spread over the train camera groups in
    proportion to their counts (at least one each; explicit azimuth lists are replaced by
    even spacing from the group's offset; with fewer views than train groups the last
    groups are dropped): one ``cameras.groups=[...]`` override. ``res`` sets
    ``render.width``; ``render.height`` keeps the config's aspect ratio. ``spp``, ``seed``,
    ``variant`` set ``render.*``; ``world_pose`` sets ``world_pose.euler_xyz_deg`` (degrees).
    """
    out: list[str] = []
    if views is not None:
        if views < 1:
            raise ValueError(f"--views: need at least 1 train view, got {views}")
        groups = [g for g in cfg.cameras.groups if g.split == "train"]
        if not groups:
            raise ValueError(f"{cfg.source}: --views given but the config has no train cameras")
        groups = groups[:views]
        total = sum(g.count for g in groups)
        counts = [max(1, math.floor(views * g.count / total)) for g in groups]
        order = sorted(range(len(groups)), key=lambda i: -groups[i].count)
        i = 0
        while sum(counts) < views:
            counts[order[i % len(order)]] += 1
            i += 1
        while sum(counts) > views:
            j = max(range(len(counts)), key=lambda k: counts[k])
            counts[j] -= 1
        new = {
            id(g): {"count": n, "azimuths_deg": None} for g, n in zip(groups, counts, strict=True)
        }
        kept = [  # identity: two groups may be equal configs
            {**g.model_dump(), **new.get(id(g), {})}
            for g in cfg.cameras.groups
            if g.split != "train" or id(g) in new
        ]
        out.append(f"cameras.groups={json.dumps(kept)}")
    if res is not None:
        if res < 1:
            raise ValueError(f"--res: width must be positive, got {res}")
        h = cfg.render.height or cfg.render.width
        out += [f"render.width={res}", f"render.height={max(1, round(res * h / cfg.render.width))}"]
    if spp is not None:
        if spp < 1:
            raise ValueError(f"--spp: must be positive, got {spp}")
        out.append(f"render.spp={spp}")
    if seed is not None:
        out.append(f"render.seed={seed}")
    if variant is not None:
        out.append(f"render.variant={json.dumps(variant)}")
    if world_pose is not None:
        if len(world_pose) != 3:
            raise ValueError(f"--world-pose: need 3 Euler angles in degrees, got {world_pose}")
        out.append(f"world_pose.euler_xyz_deg={json.dumps([float(a) for a in world_pose])}")
    return out


def apply_overrides(cfg: DatasetConfig, **flags: Any) -> DatasetConfig:
    """A copy of ``cfg`` with nesp-datagen's convenience flags applied (:func:`flag_overrides`:
    ``views``, ``res``, ``spp``, ``seed``, ``variant``, ``world_pose``)."""
    return with_overrides(cfg, flag_overrides(cfg, **flags))


def _fingerprint(cfg: DatasetConfig, with_capture: bool = True) -> str:
    data = cfg.to_dict()
    data.pop("source", None)
    data["render"].pop("variant", None)  # any variant renders the same images
    if data["render"].get("spectral") is None:  # colour datasets: as before the bands
        data["render"].pop("spectral", None)
    if data["capture"]["kind"] == "stokes" or not with_capture:
        data.pop("capture")  # the fingerprint of datasets made before the camera model
    for group in data["cameras"]["groups"]:  # groups without their own spp: as before
        if group.get("spp") is None:
            group.pop("spp", None)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def dataset_mismatch(cfg: DatasetConfig, out: str | Path) -> str | None:
    """Why ``out`` is not a complete nesp-datagen dataset of ``cfg``'s settings, or None when
    it is (its manifest's fingerprint matches and ``transforms.json`` exists). Renders nothing."""
    out = Path(out)
    manifest = out / MANIFEST
    if not manifest.is_file():
        return f"{out} has no {MANIFEST} (not made by nesp-datagen)"
    if json.loads(manifest.read_text()).get("fingerprint") != _fingerprint(cfg):
        return (
            f"{out} was generated with other settings than {cfg.source} (scene, cameras, "
            "resolution, spp, seed or capture)"
        )
    if not (out / "transforms.json").is_file():
        return f"{out} is incomplete (no transforms.json: views are missing)"
    return None


def _check_renders_source(src: Path, out: Path, cfg: DatasetConfig) -> None:
    """ValueError unless ``src`` is a dataset rendered with ``cfg``'s settings (capture aside)."""
    manifest = src / MANIFEST
    if not manifest.is_file():
        raise ValueError(f"--renders-from: {src} has no {MANIFEST}; not a nesp-datagen folder")
    if src.resolve() == out.resolve():
        raise ValueError(f"--renders-from: {src} is the output folder itself")
    info = json.loads(manifest.read_text())
    # a capture.kind stokes set's fingerprint leaves the capture out already
    if info.get("render_fingerprint", info.get("fingerprint")) != _fingerprint(cfg, False):
        raise ValueError(
            f"--renders-from: {src} was rendered with other settings (scene, cameras, "
            "resolution, spp or seed; only the capture may differ)"
        )


def _prepare_out(out: Path, cfg: DatasetConfig, overwrite: bool, resume: bool) -> None:
    if overwrite and resume:
        raise ValueError("--overwrite and --resume exclude each other")
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if resume:
            manifest = out / MANIFEST
            if not manifest.is_file():
                raise ValueError(f"--resume: {out} has no {MANIFEST}; not a nesp-datagen folder")
            old = json.loads(manifest.read_text()).get("fingerprint")
            if old != _fingerprint(cfg):
                raise ValueError(
                    f"--resume: {out} was generated with different settings (config, views, "
                    "resolution, spp or seed); use --overwrite to start again"
                )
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


def parse_shard(text: str) -> tuple[int, int]:
    """``"K/N"`` → (k, n) with 0 <= k < n; ``ValueError`` naming the bad value otherwise."""
    try:
        k_text, n_text = text.split("/")
        k, n = int(k_text), int(n_text)
    except ValueError:
        raise ValueError(f"--shard: expected K/N (e.g. 0/2), got {text!r}") from None
    if n < 1 or not 0 <= k < n:
        raise ValueError(f"--shard: need 0 <= K < N, got {text!r}")
    return k, n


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
) -> GenerationResult:
    """Render every camera of ``cfg`` into ``out`` (see the module docstring for the layout).

    The Mitsuba variant is chosen by :func:`data_gen.variant.choose_variant` from
    ``cfg.render.variant`` before Mitsuba is first imported. ``shard=(k, n)`` renders only
    the views i with i % n == k (implies ``resume``; ``overwrite`` is refused, since shards
    started together would delete each other's views). ``renders_from`` reads the clean
    renders from that dataset instead of rendering (see the module docstring).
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
        _check_renders_source(renders_from, out, cfg)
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

    fingerprint = _fingerprint(cfg)
    write_text_atomic(
        out / MANIFEST,
        json.dumps(
            {
                "fingerprint": fingerprint,
                "render_fingerprint": _fingerprint(cfg, False),
                "generator": "nesp-datagen",
            },
            indent=1,
        ),
    )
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
        "fingerprint": fingerprint,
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
