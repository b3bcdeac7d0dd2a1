"""From a folder of raw DoFP frames to a dataset of ours: Stokes EXRs, masks, recovered cameras.

:func:`dataset_from_raw` (the ``nesp-capture`` command) runs four stages:

1. **scan** (:mod:`nesp_s2l2.capture.raw_folder`): every ``*.png`` / ``*.tif`` / ``*.tiff`` in the
   folder (sorted by name) must be a raw mosaic (one grey channel, 8 or 16 bits, whole sensor
   cells) and all of one size;
2. **demosaic** (:mod:`nesp_s2l2.capture.demosaic`): each frame → camera-frame Stokes
   ``(H, W, C, 4)`` and its observed mask, written as ``images/<name>.exr`` and
   ``masks/<name>.npy``; and an 8-bit tone-mapped s0 image for SfM;
3. **SfM** (:mod:`nesp_s2l2.capture.sfm`, pycolmap): ``sfm/`` holds the s0 images, COLMAP's
   database and the sparse model, with a manifest (``sfm/.nesp_capture_sfm.json``,
   :mod:`nesp_s2l2.io.manifest`) fingerprinting the raw files' contents and every setting that
   feeds SfM. A finished SfM whose fingerprint matches is reused, not redone (so changing
   ``--up`` or the held-out views reruns in seconds). Fewer than half the frames registered is
   an error naming them; a few left out are dropped with a warning;
4. **write** (:mod:`nesp_s2l2.capture.transforms_json`): the world levelled, the scene box
   from the sparse points, and ``transforms.json`` (nerfstudio-style intrinsics, per frame
   ``file_path``, ``mask_path``, ``transform_matrix``, ``split``).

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nesp_s2l2.capture.demosaic import TONE_MAP, demosaic_frames
from nesp_s2l2.capture.raw_folder import (
    CaptureError,
    RawFrame,
    auto_white_level,
    holdout_names,
    listing,
    scan_raw_frames,
)
from nesp_s2l2.capture.sfm import SfmSettings, read_sfm, require_pycolmap, run_sfm
from nesp_s2l2.capture.transforms_json import GENERATOR, capture_transforms, check_registered
from nesp_s2l2.capture.world import UP_CHOICES
from nesp_s2l2.data.dofp import PATTERNS
from nesp_s2l2.io.atomic import write_json_atomic
from nesp_s2l2.io.manifest import fingerprint, mismatch, write_manifest

__all__ = [
    "SFM_MANIFEST",
    "GENERATOR",
    "CaptureError",
    "CaptureSettings",
    "dataset_from_raw",
]

SFM_MANIFEST = ".nesp_capture_sfm.json"


@dataclass(frozen=True)
class CaptureSettings:
    """Settings of :func:`dataset_from_raw`.

    ``white_level``: the raw value of a full pixel (None: :func:`auto_white_level`).
    ``up``: :data:`nesp_s2l2.capture.world.UP_CHOICES`. ``holdout_every``: every N-th frame is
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
            "tone_map": TONE_MAP,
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


def _is_capture_output(out: Path) -> bool:
    if (out / "sfm" / SFM_MANIFEST).is_file():
        return True
    try:
        return json.loads((out / "transforms.json").read_text()).get("generator") == GENERATOR
    except (OSError, ValueError, AttributeError):
        return False


def dataset_from_raw(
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
    held = holdout_names(frames, settings.holdout_every, settings.holdout)  # bad names fail early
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
            demosaic_frames(frames, settings.sensor, white, staged, s0_dir, report)
            bars.close()
            if reuse:
                log(
                    f"[nesp-capture] reusing the finished SfM in {sfm_dir} (same frames, "
                    "same settings)"
                )
                result = read_sfm(sfm_dir / "sparse")
                left_out = check_registered(frames, result)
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
                        f"left out: {listing([fr.path.name for fr in frames])} (the frames "
                        "need more overlap and texture)"
                    )
                result = found
                left_out = check_registered(frames, result)
                write_manifest(sfm_staged / SFM_MANIFEST, GENERATOR, inputs=sfm_print)
                _replace_dir(sfm_staged, sfm_dir)
            t_write = time.perf_counter()
            doc = capture_transforms(
                frames,
                result,
                sensor=settings.sensor,
                white=white,
                up=settings.up,
                held=held,
                sfm=settings.sfm,
                raw_dir=raw_dir,
                left_out=left_out,
            )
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
            f"dropped: {listing(left_out)}"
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
