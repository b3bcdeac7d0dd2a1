"""The first stage of ``nesp-capture`` (:mod:`nesp_s2l2.capture.pipeline`): the folder of raw
frames, scanned and checked, and which of its frames are held out.

:func:`scan_raw_frames` takes every ``*.png`` / ``*.tif`` / ``*.tiff`` in the folder (sorted by
name); each must be a raw mosaic (one grey channel, 8 or 16 bits, whole sensor cells) and all
of one size, else :class:`CaptureError` names the bad file or sizes in one line.
:func:`auto_white_level` reads the white level off the frames; :func:`holdout_names` picks the
``test`` frames (every N-th, nerfstudio's ``eval_interval`` split, or named ones).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nesp_s2l2.data.dofp import check_mosaic_shape
from nesp_s2l2.io.raw import RAW_SUFFIXES

__all__ = [
    "CaptureError",
    "RawFrame",
    "scan_raw_frames",
    "auto_white_level",
    "holdout_names",
    "listing",
]

_NOT_RAW_SUFFIXES = (".jpg", ".jpeg", ".bmp", ".webp", ".heic", ".exr", ".dng", ".cr2", ".nef")


class CaptureError(ValueError):
    """Bad input or a failed stage; the message is one line naming the bad value."""


@dataclass(frozen=True)
class RawFrame:
    """One raw frame of the input folder: its path, (height, width), dtype name."""

    path: Path
    shape: tuple[int, int]
    dtype: str

    @property
    def stem(self) -> str:
        return self.path.stem


def listing(names: list[str], limit: int = 8) -> str:
    """The first ``limit`` names, comma-separated, and how many more there are."""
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
                f"({listing(others, 3)}): nesp-capture needs the camera's raw mosaics as "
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
            f"{len(names)} of {w}x{h} ({listing(names, 3)})"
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
        raise CaptureError(f"--raw: several frames share a name: {listing(twins, 3)}")
    return frames


def auto_white_level(frames: list[RawFrame], read: Callable[[Path], np.ndarray]) -> float:
    """The raw value of a full pixel: 255 for 8-bit frames; for 16-bit ones 65520 when the
    low 4 bits of every value of the first frame are 0 (12-bit values saved MSB-aligned, as
    the camera SDKs write Mono12 frames, :mod:`nesp_s2l2.io.raw`), else 65535."""
    if frames[0].dtype == "uint8":
        return 255.0
    first = read(frames[0].path)
    return 65520.0 if not np.any(first & 0xF) else 65535.0


def holdout_names(frames: list[RawFrame], every: int, names: tuple[str, ...]) -> set[str]:
    """Stems of the frames held out as ``test``: the named ones (file names or stems; an
    unknown name is an error), else every ``every``-th (0, every, 2·every, …)."""
    stems = [fr.stem for fr in frames]
    if names:
        wanted = {Path(n).stem for n in names}
        unknown = sorted(wanted - set(stems))
        if unknown:
            raise CaptureError(f"--holdout: no such frames: {listing(unknown, 5)}")
        return wanted
    if every == 0:
        return set()
    return {s for i, s in enumerate(stems) if i % every == 0}
