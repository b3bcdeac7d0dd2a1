"""Stokes images in OpenEXR files, addressed by channel NAME, never by position.

Mitsuba's ``stokes`` integrator names its channels ``S0.R, S0.G, S0.B, S1.R, …, S3.B``
(component ``S<k>``, colour suffix). OpenEXR stores channels sorted by name, so the position
of a channel in a file says nothing; everything here looks channels up by name.

Layouts understood by :func:`read_stokes_exr`:

- ``S0.R … S3.B`` (Mitsuba; any colour suffixes, e.g. ``S0.550``) → ``(H, W, C, 4)`` with the
  colours in the requested order (default: R, G, B if present, else sorted suffixes);
- ``s0.R … s3.B`` (same with lower-case component letters);
- ``s0, s1, s2, s3`` or ``S0 … S3`` (one colour, NeSpoF's per-wavelength files) → C = 1.

Other channels (R, G, B, A, …) are ignored by the Stokes reader and available through
:func:`read_exr_channels`. Images are ``(H, W, …)`` with row 0 at the top.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import OpenEXR

from nesp_s2l2.io.atomic import atomic_path

__all__ = [
    "read_exr_channels",
    "write_exr_channels",
    "read_stokes_exr",
    "read_stokes_exr_with_channels",
    "write_stokes_exr",
    "stokes_channel_names",
]

_STOKES_NAME = re.compile(r"^[sS]([0-3])(?:[._](.+))?$")
_RGB_ORDER = ("R", "G", "B")


def stokes_channel_names(channels: Sequence[str] = _RGB_ORDER) -> list[str]:
    """Mitsuba's channel names for Stokes images: ``S0.R, S0.G, S0.B, S1.R, …, S3.B``."""
    return [f"S{k}.{c}" for k in range(4) for c in channels]


def read_exr_channels(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """All channels of an EXR file as ``{name: (H, W) float32}``, row 0 at the top."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"EXR file not found: {path}")
    try:
        with OpenEXR.File(str(path), separate_channels=True) as exr:
            return {
                name: np.asarray(ch.pixels, dtype=np.float32) for name, ch in exr.channels().items()
            }
    except Exception as exc:  # OpenEXR raises bare RuntimeErrors without the path
        raise ValueError(f"{path}: cannot read as OpenEXR ({exc})") from exc


def write_exr_channels(
    path: str | os.PathLike, channels: Mapping[str, np.ndarray], *, half: bool = False
) -> None:
    """Write ``{name: (H, W)}`` channels atomically (temporary file, then ``os.replace``).

    Args:
        path: destination file (``.exr``); its folder must exist.
        channels: channel name → ``(H, W)`` array, all the same shape.
        half: store 16-bit floats instead of 32-bit.
    """
    path = Path(path)
    if not channels:
        raise ValueError(f"{path}: no channels to write")
    shapes = {name: np.shape(a) for name, a in channels.items()}
    first = next(iter(shapes.values()))
    if len(first) != 2 or any(s != first for s in shapes.values()):
        raise ValueError(f"{path}: channels must all be (H, W) arrays of one shape, got {shapes}")
    dtype = np.float16 if half else np.float32
    data = {name: np.ascontiguousarray(np.asarray(a), dtype=dtype) for name, a in channels.items()}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path) as tmp, OpenEXR.File(header, data) as exr:
        exr.write(str(tmp))


def _parse_stokes_channels(names: Sequence[str]) -> dict[str, dict[int, str]]:
    """colour suffix ('' for one-colour files) → {component k: channel name}."""
    found: dict[str, dict[int, str]] = {}
    for name in names:
        match = _STOKES_NAME.match(name)
        if match is None:
            continue
        k, colour = int(match.group(1)), match.group(2) or ""
        found.setdefault(colour, {})[k] = name
    return found


def _default_colour_order(colours: Sequence[str]) -> list[str]:
    if set(_RGB_ORDER) <= set(colours) and len(colours) == 3:
        return list(_RGB_ORDER)

    def key(c: str) -> tuple[int, float, str]:
        try:
            return (0, float(c), c)
        except ValueError:
            return (1, 0.0, c)

    return sorted(colours, key=key)


def read_stokes_exr(path: str | os.PathLike, channels: Sequence[str] | None = None) -> np.ndarray:
    """Read a Stokes image by channel name.

    Args:
        path: EXR file with channels ``S<k>.<colour>`` (k = 0..3) or ``s0..s3``.
        channels: colour suffixes to read, in this order (e.g. ``("R", "G", "B")``). Default:
            R, G, B when the file holds exactly those, else all colours sorted (numerically
            where they are numbers, e.g. wavelengths); ``[""]`` means the one-colour layout.

    Returns:
        ``(H, W, C, 4)`` float32 array, ``[..., k]`` = S_k, row 0 at the top.

    Raises:
        ValueError: naming the file and the missing channel names.
    """
    stokes, _ = read_stokes_exr_with_channels(path, channels)
    return stokes


def read_stokes_exr_with_channels(
    path: str | os.PathLike, channels: Sequence[str] | None = None
) -> tuple[np.ndarray, list[str]]:
    """Like :func:`read_stokes_exr`, also returning the colour suffixes read (``[""]`` for
    one-colour files)."""
    data = read_exr_channels(path)
    found = _parse_stokes_channels(list(data))
    if not found:
        raise ValueError(
            f"{path}: no Stokes channels (expected S0.R … S3.B or s0 … s3), found {sorted(data)}"
        )
    colours = list(channels) if channels is not None else _default_colour_order(list(found))
    missing = [
        f"S{k}{'.' + c if c else ''}"
        for c in colours
        for k in range(4)
        if k not in found.get(c, {})
    ]
    if missing:
        raise ValueError(f"{path}: missing Stokes channels {missing}; found {sorted(data)}")
    stokes = np.stack(
        [np.stack([data[found[c][k]] for k in range(4)], axis=-1) for c in colours], axis=-2
    )
    return stokes.astype(np.float32, copy=False), colours


def write_stokes_exr(
    path: str | os.PathLike,
    stokes: np.ndarray,
    channels: Sequence[str] = _RGB_ORDER,
    *,
    extra: Mapping[str, np.ndarray] | None = None,
    half: bool = False,
) -> None:
    """Write an ``(H, W, C, 4)`` Stokes image as channels ``S<k>.<colour>`` atomically.

    Args:
        path: destination ``.exr`` file.
        stokes: ``(H, W, C, 4)`` array (numpy or torch), ``[..., k]`` = S_k, row 0 at the top.
        channels: the C colour suffixes, e.g. ``("R", "G", "B")``.
        extra: further ``(H, W)`` channels to store (e.g. ``{"R": …, "G": …, "B": …}``).
        half: store 16-bit floats.
    """
    arr = stokes.detach().cpu().numpy() if hasattr(stokes, "detach") else np.asarray(stokes)
    if arr.ndim != 4 or arr.shape[-1] != 4:
        raise ValueError(f"stokes: expected shape (H, W, C, 4), got {tuple(arr.shape)}")
    channels = list(channels)
    if len(channels) != arr.shape[2] or len(set(channels)) != len(channels):
        raise ValueError(
            f"channels: need {arr.shape[2]} distinct colour names for stokes of shape "
            f"{tuple(arr.shape)}, got {channels}"
        )
    out: dict[str, np.ndarray] = {}
    for ci, colour in enumerate(channels):
        for k in range(4):
            out[f"S{k}.{colour}" if colour else f"S{k}"] = arr[:, :, ci, k]
    for name, image in (extra or {}).items():
        if name in out:
            raise ValueError(f"extra: channel {name!r} clashes with a Stokes channel")
        out[name] = np.asarray(image)
    write_exr_channels(path, out, half=half)
