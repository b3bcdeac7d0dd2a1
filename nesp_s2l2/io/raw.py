"""Raw sensor mosaics on disk: one grey PNG (or TIFF) per capture, 8 or 16 bits per pixel.

Polarization-camera SDKs (FLIR Spinnaker, LUCID Arena) save a 12-bit raw frame as a 16-bit
grey PNG with the 12-bit value MSB-aligned, i.e. shifted left by 4 (full scale 65520 ≈ 65535);
8-bit frames are saved as they are. :func:`write_raw_png` writes that way; :func:`read_raw`
returns the stored integers unchanged (the caller knows the white level).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from nesp_s2l2.io.atomic import atomic_path

__all__ = ["read_raw", "write_raw_png", "RAW_SUFFIXES"]

RAW_SUFFIXES = (".png", ".tif", ".tiff")


def read_raw(path: str | os.PathLike) -> np.ndarray:
    """A raw mosaic file → ``(H, W)`` uint8 or uint16 array, values as stored.

    Raises:
        FileNotFoundError: the file does not exist.
        ValueError (naming the file): not a one-channel 8/16-bit image.
    """
    import imageio.v3 as iio

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"raw image not found: {path}")
    try:
        image = np.asarray(iio.imread(path))
    except Exception as exc:  # imageio raises several types for unreadable files
        raise ValueError(f"{path}: not a readable image ({exc})") from exc
    if image.ndim != 2:
        raise ValueError(
            f"{path}: a raw mosaic must be one grey channel (H, W), got shape {image.shape}"
        )
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"{path}: a raw mosaic must be 8 or 16 bits, got {image.dtype}")
    return image


def write_raw_png(path: str | os.PathLike, values: np.ndarray, bits: int) -> Path:
    """Write ``(H, W)`` integer sensor values of ``bits`` bits (1..16) as a 16-bit grey PNG,
    MSB-aligned (shifted left by ``16 − bits``), atomically; returns the path."""
    import imageio.v3 as iio

    values = np.asarray(values)
    if values.ndim != 2:
        raise ValueError(f"values: expected an (H, W) mosaic, got shape {values.shape}")
    if not 1 <= bits <= 16:
        raise ValueError(f"bits: must be in 1..16, got {bits}")
    if values.size and (values.min() < 0 or values.max() > 2**bits - 1):
        raise ValueError(f"values: must lie in [0, {2**bits - 1}] for {bits} bits")
    stored = (values.astype(np.uint32) << (16 - bits)).astype(np.uint16)
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, stored, extension=".png")
    return Path(path)
