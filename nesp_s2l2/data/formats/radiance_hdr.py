"""Radiance RGBE (``.hdr``) images, read and written in numpy (no OpenCV / FreeImage needed).

The format is Greg Ward's: a text header (``#?RADIANCE`` or ``#?RGBE``, ``FORMAT=32-bit_rle_rgbe``,
a blank line, the resolution line ``-Y H +X W`` = rows top to bottom, columns left to right),
then 4 bytes per pixel: R, G, B mantissas sharing one exponent E. A pixel decodes to
``(byte + 0.5) · 2^(E − 136)`` (Radiance's ``colr_color``; E = 0 is black) and is encoded with the
largest channel v as ``frexp(v) = (m, e)``, bytes ``floor(c · 256 m / v)``, E = e + 128. So a
channel carries a relative error of at most 2⁻⁸ of the pixel's largest channel (0.2–0.4 %), and
negative values cannot be stored (clipped to 0). Scanlines may be run-length encoded ("new"
RLE: each scanline starts with 2, 2, W >> 8, W & 255, then each of the 4 components in runs);
the writer writes them flat, which every reader accepts.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["read_hdr", "write_hdr", "hdr_size", "encode_rgbe", "decode_rgbe"]


def encode_rgbe(rgb: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` float (negatives clipped to 0) → ``(H, W, 4)`` uint8 RGBE."""
    rgb = np.maximum(np.asarray(rgb, dtype=np.float64), 0.0)
    if not np.isfinite(rgb).all():
        raise ValueError("RGBE: values must be finite")
    v = rgb.max(axis=-1)
    mantissa, exponent = np.frexp(v)
    out = np.zeros(rgb.shape[:-1] + (4,), np.uint8)
    ok = v > 1e-32
    scale = np.where(ok, mantissa * 256.0 / np.where(ok, v, 1.0), 0.0)
    out[..., :3] = np.clip(np.floor(rgb * scale[..., None]), 0, 255).astype(np.uint8)
    out[..., 3] = np.where(ok, exponent + 128, 0).astype(np.uint8)
    return out


def decode_rgbe(rgbe: np.ndarray) -> np.ndarray:
    """``(H, W, 4)`` uint8 RGBE → ``(H, W, 3)`` float32 (Radiance's ``colr_color``)."""
    rgbe = np.asarray(rgbe)
    e = rgbe[..., 3].astype(np.int32)
    factor = np.where(e > 0, np.ldexp(1.0, e - 136), 0.0)
    return ((rgbe[..., :3].astype(np.float64) + 0.5) * factor[..., None]).astype(np.float32)


def write_hdr(path: str | os.PathLike, rgb: np.ndarray) -> None:
    """Write ``(H, W, 3)`` linear floats (row 0 at the top) as a flat RGBE ``.hdr``."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"{path}: an RGBE image is (H, W, 3), got {rgb.shape}")
    header = (
        f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {rgb.shape[0]} +X {rgb.shape[1]}\n"
    ).encode("ascii")
    with open(path, "wb") as f:
        f.write(header + encode_rgbe(rgb).tobytes())


def _read_scanlines(data: bytes, pos: int, height: int, width: int, path: Path) -> np.ndarray:
    out = np.empty((height, width, 4), np.uint8)
    buf = np.frombuffer(data, np.uint8)
    for row in range(height):
        if pos + 4 > len(buf):
            raise ValueError(f"{path}: truncated RGBE data at row {row} of {height}")
        head = buf[pos : pos + 4]
        rle = 8 <= width < 32768 and head[0] == 2 and head[1] == 2 and not head[2] & 128
        if not rle:  # flat (or old-style, unsupported) scanline
            end = pos + 4 * width
            if end > len(buf):
                raise ValueError(f"{path}: truncated RGBE data at row {row} of {height}")
            out[row] = buf[pos:end].reshape(width, 4)
            pos = end
            continue
        if (int(head[2]) << 8 | int(head[3])) != width:
            raise ValueError(f"{path}: RLE scanline {row} length does not match width {width}")
        pos += 4
        for comp in range(4):
            col = 0
            while col < width:
                if pos >= len(buf):
                    raise ValueError(f"{path}: truncated RLE data at row {row}")
                count = int(buf[pos])
                pos += 1
                if count > 128:  # a run
                    count -= 128
                    if col + count > width or pos >= len(buf):
                        raise ValueError(f"{path}: bad RLE run at row {row}")
                    out[row, col : col + count, comp] = buf[pos]
                    pos += 1
                else:
                    if count == 0 or col + count > width or pos + count > len(buf):
                        raise ValueError(f"{path}: bad RLE dump at row {row}")
                    out[row, col : col + count, comp] = buf[pos : pos + count]
                    pos += count
                col += count
    return out


def read_hdr(path: str | os.PathLike) -> np.ndarray:
    """Read an RGBE ``.hdr`` → ``(H, W, 3)`` float32, row 0 at the top; one-line errors
    naming the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not found")
    data = path.read_bytes()
    if not (data.startswith(b"#?RADIANCE") or data.startswith(b"#?RGBE")):
        raise ValueError(f"{path}: not a Radiance RGBE file (no #?RADIANCE header)")
    end = data.find(b"\n\n")
    if end < 0:
        raise ValueError(f"{path}: RGBE header has no blank line")
    header = data[:end].decode("ascii", "replace").splitlines()
    fmt = [line for line in header if line.startswith("FORMAT=")]
    if fmt and fmt[0].strip() != "FORMAT=32-bit_rle_rgbe":
        raise ValueError(f"{path}: {fmt[0].strip()} is not supported (only 32-bit_rle_rgbe)")
    line_end = data.find(b"\n", end + 2)
    res = data[end + 2 : line_end].decode("ascii", "replace").split()
    if len(res) != 4 or res[0] != "-Y" or res[2] != "+X":
        raise ValueError(f"{path}: resolution line {' '.join(res)!r} is not '-Y H +X W'")
    height, width = int(res[1]), int(res[3])
    return decode_rgbe(_read_scanlines(data, line_end + 1, height, width, path))


def hdr_size(path: str | os.PathLike) -> tuple[int, int]:
    """(width, height) from an RGBE file's resolution line, without decoding the pixels."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not found")
    with open(path, "rb") as f:
        head = f.read(4096)
    end = head.find(b"\n\n")
    line = head[end + 2 : head.find(b"\n", end + 2)].decode("ascii", "replace").split()
    if end < 0 or len(line) != 4 or line[0] != "-Y" or line[2] != "+X":
        raise ValueError(f"{path}: not an RGBE file with a '-Y H +X W' resolution line")
    return int(line[3]), int(line[1])
