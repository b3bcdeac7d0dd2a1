"""From a folder of raw DoFP frames to a dataset of ours: Stokes EXRs, masks, recovered cameras.

:func:`capture_dataset` (the ``nesp-capture`` command) runs four stages:

1. **scan**: every ``*.png`` / ``*.tif`` / ``*.tiff`` in the folder (sorted by name) must be a
   raw mosaic (one grey channel, 8 or 16 bits, whole sensor cells) and all of one size;
2. **demosaic**: each frame → camera-frame Stokes ``(H, W, C, 4)`` and its observed mask
   (:func:`nesp_s2l2.data.dofp.raw_image_to_stokes`: s3 never observed, saturated pixels
   masked), written as ``images/<name>.exr`` and ``masks/<name>.npy``; and an 8-bit s0 image
   for SfM, tone-mapped: s0 / 2 relative to the white level (1 = an unpolarized full-well
   pixel), raised to 1/2.2 (sRGB-like, lifting the shadows where SIFT finds most features);
3. **SfM** (:mod:`nesp_s2l2.data.sfm`, pycolmap): ``sfm/`` holds the s0 images, COLMAP's
   database and the sparse model, with a manifest (``sfm/.nesp_capture_sfm.json``,
   :mod:`nesp_s2l2.io.manifest`) fingerprinting the raw files' contents and every setting that
   feeds SfM. A finished SfM whose fingerprint matches is reused, not redone (so changing
   ``--up`` or the held-out views reruns in seconds). Fewer than half the frames registered is
   an error naming them; a few left out are dropped with a warning;
4. **write**: the world levelled (:func:`nesp_s2l2.data.world.world_transform`), the scene box
   from the sparse points (:func:`nesp_s2l2.data.world.scene_box`), and ``transforms.json``:
   nerfstudio-style intrinsics (``fl_x, fl_y, cx, cy, w, h``, ``camera_model: OPENCV``,
   ``k1, k2, p1, p2``; at the top level when every frame shares one camera, else per frame),
   per frame ``file_path``, ``mask_path``, ``transform_matrix`` (OpenGL camera-to-world),
   ``split``.

Held-out views: every N-th frame (indices 0, N, 2N, …; nerfstudio's ``eval_interval`` split,
``get_train_eval_split_interval``) or named frames get ``split: test``. They go through SfM
with the others, so their poses are recovered the same way; training sees only ``train``.

Nothing half-written is left behind: the stages write into hidden staging folders inside the
output folder that are renamed into place when complete (``sfm/`` as soon as SfM succeeded,
``images/``, ``masks/`` and lastly ``transforms.json`` at the end); on an error the staging
folders are removed, and an output folder this run created is removed with them.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, astuple, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nesp_s2l2.data.dofp import PATTERNS, check_mosaic_shape, pattern_channels, raw_image_to_stokes
from nesp_s2l2.data.loaders import MONO, STOKES_FRAME
from nesp_s2l2.data.sfm import SfmResult, SfmSettings, read_sfm, require_pycolmap, run_sfm
from nesp_s2l2.data.types import Intrinsics
from nesp_s2l2.data.world import UP_CHOICES, scene_box, transform_c2w, world_transform
from nesp_s2l2.io.atomic import atomic_path, write_json_atomic
from nesp_s2l2.io.exr import write_stokes_exr
from nesp_s2l2.io.manifest import fingerprint, mismatch, write_manifest
from nesp_s2l2.io.raw import RAW_SUFFIXES

__all__ = [
    "SFM_MANIFEST",
    "GENERATOR",
    "CaptureError",
    "CaptureSettings",
    "RawFrame",
    "scan_raw_frames",
    "auto_white_level",
    "tone_map_s0",
    "holdout_names",
    "capture_dataset",
]

SFM_MANIFEST = ".nesp_capture_sfm.json"
GENERATOR = "nesp-capture"
_TONE_MAP = "s0/2 of white level, gamma 1/2.2, 8 bit"  # part of the SfM fingerprint
_NOT_RAW_SUFFIXES = (".jpg", ".jpeg", ".bmp", ".webp", ".heic", ".exr", ".dng", ".cr2", ".nef")


class CaptureError(ValueError):
    """Bad input or a failed stage; the message is one line naming the bad value."""


@dataclass(frozen=True)
class CaptureSettings:
    """Settings of :func:`capture_dataset`.

    ``white_level``: the raw value of a full pixel (None: :func:`auto_white_level`).
    ``up``: :data:`nesp_s2l2.data.world.UP_CHOICES`. ``holdout_every``: every N-th frame is
    held out as ``test`` (0: none); ``holdout``: names (file names or stems) to hold out
    instead.
    """

    sensor: str = "IMX250MZR"
    white_level: float | None = None
    up: str = "auto"
    holdout_every: int = 8
    holdout: tuple[str, ...] = ()
    sfm: SfmSettings = field(default_factory=SfmSettings)

    def __post_init__(self) -> None:
        if self.sensor not in PATTERNS:
            raise CaptureError(
                f"--sensor: unknown DoFP sensor {self.sensor!r} (known: {', '.join(PATTERNS)})"
            )
        if self.up not in UP_CHOICES:
            raise CaptureError(f"--up: unknown choice {self.up!r} (known: {', '.join(UP_CHOICES)})")
        if self.holdout_every < 0:
            raise CaptureError(f"--holdout-every: must be >= 0, got {self.holdout_every}")
        if self.white_level is not None and not self.white_level > 0:
            raise CaptureError(f"--white-level: must be > 0, got {self.white_level}")


@dataclass(frozen=True)
class RawFrame:
    """One raw frame of the input folder: its path, (height, width), dtype name."""

    path: Path
    shape: tuple[int, int]
    dtype: str

    @property
    def stem(self) -> str:
        return self.path.stem


def _listing(names: list[str], limit: int = 8) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _image_props(path: Path) -> tuple[tuple[int, ...], str]:
    """(shape, dtype name) of an image file without decoding its pixels."""
    import imageio.v3 as iio

    try:
        props = iio.improps(path)
    except Exception as exc:  # imageio raises several types for unreadable files
        raise CaptureError(f"{path}: not a readable image ({str(exc).splitlines()[0]})") from None
    return tuple(int(n) for n in props.shape), np.dtype(props.dtype).name


def scan_raw_frames(folder: str | os.PathLike, sensor: str) -> list[RawFrame]:
    """The raw frames of ``folder`` (sorted by name), checked: each one grey channel of 8 or
    16 bits, whole cells of ``sensor``, all of one size. CaptureError (one line) otherwise."""
    folder = Path(folder)
    if not folder.is_dir():
        raise CaptureError(f"--raw: {folder} is not a folder")
    files = sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith("."))
    raws = [p for p in files if p.suffix.lower() in RAW_SUFFIXES]
    if not raws:
        others = [p.name for p in files if p.suffix.lower() in _NOT_RAW_SUFFIXES]
        if others:
            raise CaptureError(
                f"--raw: {folder} holds no raw frames but {len(others)} other images "
                f"({_listing(others, 3)}): nesp-capture needs the camera's raw mosaics as "
                "8/16-bit grey PNG or TIFF files"
            )
        raise CaptureError(f"--raw: {folder} holds no raw frames (*.png, *.tif, *.tiff)")
    frames = []
    for path in raws:
        shape, dtype = _image_props(path)
        if len(shape) != 2:
            kind = {3: "RGB", 4: "RGBA", 2: "grey + alpha"}.get(shape[-1], f"{shape[-1]}-channel")
            raise CaptureError(
                f"{path}: not a raw mosaic but a {kind} image ({shape[1]}x{shape[0]}): "
                f"nesp-capture needs the camera's raw {sensor} frames, one grey channel of "
                "8 or 16 bits"
            )
        if dtype not in ("uint8", "uint16"):
            raise CaptureError(f"{path}: a raw mosaic must be 8 or 16 bits, got {dtype}")
        frames.append(RawFrame(path, (shape[0], shape[1]), dtype))
    sizes: dict[tuple[int, int], list[str]] = {}
    for fr in frames:
        sizes.setdefault(fr.shape, []).append(fr.path.name)
    if len(sizes) > 1:
        parts = [
            f"{len(names)} of {w}x{h} ({_listing(names, 3)})"
            for (h, w), names in sorted(sizes.items(), key=lambda kv: -len(kv[1]))
        ]
        raise CaptureError(f"--raw: frames of mixed size in {folder}: " + "; ".join(parts))
    try:
        check_mosaic_shape(frames[0].shape, sensor, str(frames[0].path))
    except ValueError as exc:
        raise CaptureError(str(exc)) from None
    stems = [fr.stem for fr in frames]
    if len(set(stems)) != len(stems):
        twins = sorted({s for s in stems if stems.count(s) > 1})
        raise CaptureError(f"--raw: several frames share a name: {_listing(twins, 3)}")
    return frames


def auto_white_level(frames: list[RawFrame], read: Callable[[Path], np.ndarray]) -> float:
    """The raw value of a full pixel: 255 for 8-bit frames; for 16-bit ones 65520 when the
    low 4 bits of every value of the first frame are 0 (12-bit values saved MSB-aligned, as
    the camera SDKs write Mono12 frames, :mod:`nesp_s2l2.io.raw`), else 65535."""
    if frames[0].dtype == "uint8":
        return 255.0
    first = read(frames[0].path)
    return 65520.0 if not np.any(first & 0xF) else 65535.0


def tone_map_s0(s0: np.ndarray) -> np.ndarray:
    """``(H, W)`` s0 in white-level units (2 = unpolarized full well) → uint8 for SfM."""
    x = np.clip(np.asarray(s0, np.float64) / 2.0, 0.0, 1.0) ** (1 / 2.2)
    return np.round(255.0 * x).astype(np.uint8)


def holdout_names(frames: list[RawFrame], every: int, names: tuple[str, ...]) -> set[str]:
    """Stems of the frames held out as ``test``: the named ones (file names or stems; an
    unknown name is an error), else every ``every``-th (0, every, 2·every, …)."""
    stems = [fr.stem for fr in frames]
    if names:
        wanted = {Path(n).stem for n in names}
        unknown = sorted(wanted - set(stems))
        if unknown:
            raise CaptureError(f"--holdout: no such frames: {_listing(unknown, 5)}")
        return wanted
    if every == 0:
        return set()
    return {s for i, s in enumerate(stems) if i % every == 0}


def _file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _sfm_fingerprint(frames: list[RawFrame], settings: CaptureSettings, white: float) -> str:
    return fingerprint(
        {
            "frames": [(fr.path.name, _file_digest(fr.path)) for fr in frames],
            "sensor": settings.sensor,
            "white_level": white,
            "tone_map": _TONE_MAP,
            "sfm": settings.sfm.fingerprint_values(),
        }
    )


def _replace_dir(staged: Path, final: Path) -> None:
    """Move the complete folder ``staged`` to ``final``, replacing an older one."""
    old = final.with_name(f".{final.name}.old-{uuid.uuid4().hex[:8]}")
    if final.exists():
        os.replace(final, old)
    os.replace(staged, final)
    shutil.rmtree(old, ignore_errors=True)


@contextmanager
def _staging(out: Path, name: str) -> Iterator[Path]:
    """A hidden folder ``out/.<name>.partial-<id>``, removed on exit unless renamed."""
    path = out / f".{name}.partial-{os.getpid()}-{uuid.uuid4().hex[:6]}"
    path.mkdir(parents=True)
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


class _Progress:
    """One tqdm bar per stage (none when disabled), and each stage's wall time."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.timings: dict[str, float] = {}
        self._bar: Any = None
        self._name: str | None = None
        self._start = 0.0

    def stage(self, name: str, total: int) -> Callable[[int], None]:
        from tqdm import tqdm

        self.close()
        self._name, self._start = name, time.perf_counter()
        self._bar = tqdm(
            total=total,
            desc=f"[nesp-capture] {name}",
            disable=not self.enabled,
            leave=True,
            dynamic_ncols=True,
        )
        return self._bar.update

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self.timings[self._name] = self.timings.get(self._name, 0.0) + (
                time.perf_counter() - self._start
            )
            self._bar = None


def _intrinsics_keys(intr: Intrinsics, width: int, height: int) -> dict[str, Any]:
    return {
        "camera_model": "OPENCV",
        "fl_x": intr.fl_x,
        "fl_y": intr.fl_y,
        "cx": intr.cx,
        "cy": intr.cy,
        "w": width,
        "h": height,
        "k1": intr.k1,
        "k2": intr.k2,
        "p1": intr.p1,
        "p2": intr.p2,
    }


def _check_registered(frames: list[RawFrame], result: SfmResult) -> list[str]:
    """Stems of the frames SfM left out; CaptureError when it registered fewer than half."""
    registered = {Path(n).stem for n in result.cameras}
    left_out = [fr.path.name for fr in frames if fr.stem not in registered]
    if 2 * (len(frames) - len(left_out)) < len(frames):
        raise CaptureError(
            f"SfM registered {len(frames) - len(left_out)} of {len(frames)} frames, fewer than "
            f"half; left out: {_listing(left_out)} (the frames need more overlap and texture)"
        )
    return left_out


def _demosaic(
    frames: list[RawFrame],
    settings: CaptureSettings,
    white: float,
    dataset_dir: Path,
    s0_dir: Path | None,
    report: Callable[[int], None],
) -> None:
    channels = pattern_channels(settings.sensor)
    names = ["" if c == MONO else c for c in channels]
    (dataset_dir / "images").mkdir()
    (dataset_dir / "masks").mkdir()
    for fr in frames:
        try:
            stokes, mask = raw_image_to_stokes(fr.path, settings.sensor, white_level=white)
        except ValueError as exc:
            raise CaptureError(str(exc)) from None
        write_stokes_exr(dataset_dir / "images" / f"{fr.stem}.exr", stokes, names)
        with atomic_path(dataset_dir / "masks" / f"{fr.stem}.npy") as tmp:
            with open(tmp, "wb") as f:
                np.save(f, mask)
        if s0_dir is not None:
            import imageio.v3 as iio

            iio.imwrite(s0_dir / f"{fr.stem}.png", tone_map_s0(stokes[..., 0].mean(-1)))
        report(1)


def _transforms(
    frames: list[RawFrame],
    result: SfmResult,
    settings: CaptureSettings,
    white: float,
    raw_dir: Path,
    left_out: list[str],
) -> dict[str, Any]:
    by_stem = {Path(n).stem: cam for n, cam in result.cameras.items()}
    kept = [fr for fr in frames if fr.stem in by_stem]
    c2ws = np.stack([by_stem[fr.stem].c2w for fr in kept])
    sim = world_transform(c2ws, result.points, settings.up)
    c2ws = transform_c2w(c2ws, sim)
    box = scene_box(sim.apply(result.points))
    held = holdout_names(frames, settings.holdout_every, settings.holdout)
    if not any(fr.stem not in held for fr in kept):
        raise CaptureError("every registered frame is held out: nothing left to train on")
    cams = [by_stem[fr.stem] for fr in kept]
    shared = len({(c.camera_id, astuple(c.intrinsics)) for c in cams}) == 1
    top = _intrinsics_keys(cams[0].intrinsics, cams[0].width, cams[0].height) if shared else {}
    frame_docs = []
    for fr, cam, c2w in zip(kept, cams, c2ws, strict=True):
        doc = {
            "file_path": f"images/{fr.stem}.exr",
            "mask_path": f"masks/{fr.stem}.npy",
            "raw": fr.path.name,
            "split": "test" if fr.stem in held else "train",
            "transform_matrix": c2w.tolist(),
        }
        if not shared:
            doc.update(_intrinsics_keys(cam.intrinsics, cam.width, cam.height))
        frame_docs.append(doc)
    return {
        "generator": GENERATOR,
        "stokes_frame": STOKES_FRAME,
        "channels": pattern_channels(settings.sensor),
        **top,
        "capture": {"sensor": settings.sensor, "white_level": white, "source": str(raw_dir)},
        "scene_bbox": box.tolist(),
        "world": {"up": settings.up, "from_sfm": sim.matrix().tolist(), "scale": sim.scale},
        "sfm": {
            "frames": len(frames),
            "registered": len(kept),
            "left_out": left_out,
            "points": int(len(result.points)),
            "reprojection_error_px": result.reprojection_error_px,
            "settings": asdict(settings.sfm),
        },
        "frames": frame_docs,
    }


def _is_capture_output(out: Path) -> bool:
    if (out / "sfm" / SFM_MANIFEST).is_file():
        return True
    try:
        return json.loads((out / "transforms.json").read_text()).get("generator") == GENERATOR
    except (OSError, ValueError, AttributeError):
        return False


def capture_dataset(
    raw_dir: str | os.PathLike,
    out: str | os.PathLike,
    settings: CaptureSettings,
    *,
    progress: bool = True,
    verbose: bool = False,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Raw DoFP frames in ``raw_dir`` → our dataset in ``out`` (module docstring).

    Returns a summary: frames, registered, left_out, sfm_reused, the stage timings in seconds
    (``timings_s``: scan, demosaic, features, matching, mapping, write) and the paths.
    Raises CaptureError (one-line message) on bad input or a failed stage, ImportError when
    pycolmap is missing; nothing half-written is left in ``out`` either way.
    """
    raw_dir, out = Path(raw_dir), Path(out)
    require_pycolmap()
    bars = _Progress(progress)
    t0 = time.perf_counter()
    frames = scan_raw_frames(raw_dir, settings.sensor)
    holdout_names(frames, settings.holdout_every, settings.holdout)  # bad names fail early
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not _is_capture_output(out))):
        raise CaptureError(
            f"--out: {out} exists and is not a nesp-capture dataset; choose another folder"
        )
    from nesp_s2l2.io.raw import read_raw

    white = settings.white_level or auto_white_level(frames, read_raw)
    sfm_print = _sfm_fingerprint(frames, settings, white)
    sfm_dir = out / "sfm"
    reuse = (sfm_dir / "sparse").is_dir() and mismatch(
        sfm_dir / SFM_MANIFEST, inputs=sfm_print
    ) is None
    bars.timings["scan"] = time.perf_counter() - t0
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        with _staging(out, "dataset") as staged, _staging(out, "sfm") as sfm_staged:
            s0_dir = None if reuse else sfm_staged / "images"
            if s0_dir is not None:
                s0_dir.mkdir()
            report = bars.stage("demosaic", len(frames))
            _demosaic(frames, settings, white, staged, s0_dir, report)
            bars.close()
            if reuse:
                log(
                    f"[nesp-capture] reusing the finished SfM in {sfm_dir} (same frames, "
                    "same settings)"
                )
                result = read_sfm(sfm_dir / "sparse")
                left_out = _check_registered(frames, result)
            else:
                try:
                    found = run_sfm(
                        s0_dir, sfm_staged, settings.sfm, stage=bars.stage, verbose=verbose
                    )
                except RuntimeError as exc:
                    raise CaptureError(str(exc)) from None
                bars.close()
                if found is None:
                    raise CaptureError(
                        f"SfM registered 0 of {len(frames)} frames (COLMAP found no model); "
                        f"left out: {_listing([fr.path.name for fr in frames])} (the frames "
                        "need more overlap and texture)"
                    )
                result = found
                left_out = _check_registered(frames, result)
                write_manifest(sfm_staged / SFM_MANIFEST, GENERATOR, inputs=sfm_print)
                _replace_dir(sfm_staged, sfm_dir)
            t_write = time.perf_counter()
            doc = _transforms(frames, result, settings, white, raw_dir, left_out)
            for name in ("images", "masks"):
                _replace_dir(staged / name, out / name)
            write_json_atomic(out / "transforms.json", doc)
            bars.timings["write"] = time.perf_counter() - t_write
    except BaseException:
        bars.close()
        if created and not (sfm_dir / SFM_MANIFEST).is_file():
            shutil.rmtree(out, ignore_errors=True)
        raise
    if left_out:
        log(
            f"[nesp-capture] warning: SfM left out {len(left_out)} of {len(frames)} frames, "
            f"dropped: {_listing(left_out)}"
        )
    splits = [f["split"] for f in doc["frames"]]
    return {
        "out": str(out),
        "frames": len(frames),
        "registered": len(frames) - len(left_out),
        "left_out": left_out,
        "train": splits.count("train"),
        "test": splits.count("test"),
        "points": doc["sfm"]["points"],
        "reprojection_error_px": result.reprojection_error_px,
        "sfm_reused": reuse,
        "white_level": white,
        "timings_s": dict(bars.timings),
    }
