"""Division-of-focal-plane (DoFP) polarization cameras: raw mosaic → linear Stokes (s0, s1, s2).

Sensors (Sony; polanalyser's layouts, checked against its demosaicing code):

- ``IMX250MZR`` (mono): a micro-polarizer on every pixel, in 2 × 2 cells
  ``[[90°, 45°], [135°, 0°]]`` (row 0 = top row of the image);
- ``IMX250MYR`` (colour): the same polarizer cells, each cell under one colour filter, the
  cells in a Bayer RGGB pattern (a 4 × 4 repeating unit; polanalyser's ``COLOR_PolarRGB``).

A pixel behind a polarizer at angle θ records I_θ = ½ (s0 + s1 cos 2θ + s2 sin 2θ).

**Angle convention.** The polarizer angle θ is measured in the displayed image from "right"
(increasing column) towards "up" (DEcreasing row), i.e. counter-clockwise on screen. That is
exactly the angle from x towards y of the pixel's Mitsuba camera Stokes frame (docs/conventions.md:
x = d × up = image right, y = image up, z = −d towards the camera), so polanalyser's
(s0, s1, s2) ARE our camera-frame Stokes parameters, with no sign change. The tempting
reading "image coordinates, y down" (θ clockwise on screen) would flip s2. Evidence
(docs/cameras.md): on polanalyser's real IMX250MZR photo of an apple, the AoLP turns with
the counter-clockwise polar angle around the fruit's outline (concentration 0.59 against
0.11 for the clockwise reading), and the test suite checks it on crops of that photo and
against Mitsuba through the simulated sensor.

Demosaicing and the Stokes fit are polanalyser's (``pa.demosaicing`` + ``pa.calcStokes``),
so the result matches its output on any raw file; polanalyser needs OpenCV (about 170 MB):
install the optional extra, ``pip install 'nesp_s2l2[dofp]'``.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

__all__ = [
    "PATTERNS",
    "METHODS",
    "CELL_ANGLES_DEG",
    "pattern_channels",
    "mono_stokes",
    "polarizer_angles",
    "colour_filter",
    "check_mosaic_shape",
    "raw_to_stokes",
    "observed_mask",
    "raw_image_to_stokes",
]

PATTERNS = ("IMX250MZR", "IMX250MYR")
METHODS = ("bilinear", "vng", "ea")  # polanalyser's codes: "", "_VNG", "_EA"
CELL_ANGLES_DEG = np.array([[90.0, 45.0], [135.0, 0.0]])  # polarizer angle of each 2x2 cell pixel
_BAYER_RGGB = np.array([[0, 1], [1, 2]])  # colour index (R, G, B) of each 2x2 block of cells
_POLANALYSER_ANGLES_DEG = (0.0, 45.0, 90.0, 135.0)  # order of pa.demosaicing's outputs
# Raw pixels that feed one output pixel, as a radius (Chebyshev) around it: bilinear exact
# (3x3 per stage; the colour path's Bayer stage works on every other pixel), the adaptive
# VNG/EA upper bounds (5x5 per stage). tests/data/test_data_dofp.py checks that one perturbed
# raw pixel changes no output pixel further away.
_SUPPORT_RADIUS = {
    ("IMX250MZR", "bilinear"): 1,
    ("IMX250MZR", "vng"): 2,
    ("IMX250MZR", "ea"): 2,
    ("IMX250MYR", "bilinear"): 3,
    ("IMX250MYR", "vng"): 6,
    ("IMX250MYR", "ea"): 6,
}


def _check_pattern(pattern: str) -> None:
    if pattern not in PATTERNS:
        raise ValueError(f"pattern: unknown DoFP sensor {pattern!r} (known: {list(PATTERNS)})")


def pattern_channels(pattern: str) -> list[str]:
    """Colour channel names of a sensor's Stokes images: ``["mono"]`` or ``["R", "G", "B"]``."""
    _check_pattern(pattern)
    return ["mono"] if pattern == "IMX250MZR" else ["R", "G", "B"]


def mono_stokes(rgb: Any) -> Any:
    """What the mono sensor sees of an R, G, B Stokes image: the mean of the three colours.

    ``(..., 3, 4)`` → ``(..., 1, 4)`` (numpy or torch, as given). The simulated IMX250MZR
    (data_gen.capture) records this; a simulated mono capture is scored against it.
    """
    if rgb.shape[-2:] != (3, 4):
        raise ValueError(f"rgb: expected (..., 3, 4) R, G, B Stokes, got {tuple(rgb.shape)}")
    return (rgb[..., 0:1, :] + rgb[..., 1:2, :] + rgb[..., 2:3, :]) / 3


def check_mosaic_shape(shape: tuple[int, ...], pattern: str, source: str = "raw") -> None:
    """ValueError naming ``source`` unless ``shape`` is a 2-D mosaic of whole cells (even
    height and width; multiples of 4 for the colour sensor's Bayer unit)."""
    _check_pattern(pattern)
    if len(shape) != 2:
        raise ValueError(f"{source}: a raw mosaic must be (H, W), got shape {tuple(shape)}")
    unit = 2 if pattern == "IMX250MZR" else 4
    h, w = shape
    if h < unit or w < unit or h % unit or w % unit:
        raise ValueError(
            f"{source}: a {pattern} mosaic needs height and width that are multiples of {unit} "
            f"(whole {unit}x{unit} units), got {w}x{h} (width x height)"
        )


def polarizer_angles(pattern: str, height: int, width: int) -> np.ndarray:
    """``(H, W)`` polarizer angle θ (radians) of each pixel, in the pixel's camera Stokes
    frame (from image right towards image up; see the module docstring)."""
    check_mosaic_shape((height, width), pattern, "polarizer_angles")
    cells = np.tile(CELL_ANGLES_DEG, (height // 2, width // 2))
    return np.deg2rad(cells)


def colour_filter(pattern: str, height: int, width: int) -> np.ndarray | None:
    """``(H, W)`` colour index (0 = R, 1 = G, 2 = B) of each pixel, or None (mono)."""
    check_mosaic_shape((height, width), pattern, "colour_filter")
    if pattern == "IMX250MZR":
        return None
    unit = np.repeat(np.repeat(_BAYER_RGGB, 2, axis=0), 2, axis=1)  # 4x4: 2x2 cells per colour
    return np.tile(unit, (height // 4, width // 4))


def _polanalyser() -> Any:
    try:
        import polanalyser
    except ImportError as exc:
        raise ImportError(
            "reading DoFP raw mosaics needs polanalyser and OpenCV "
            f"({exc}); install them with: pip install 'nesp_s2l2[dofp]' "
            "(or: pip install polanalyser opencv-python-headless)"
        ) from exc
    return polanalyser


def raw_to_stokes(raw: Any, pattern: str = "IMX250MZR", method: str = "bilinear") -> np.ndarray:
    """Demosaic a DoFP raw mosaic and fit linear Stokes parameters (polanalyser).

    Args:
        raw: ``(H, W)`` raw mosaic, uint8, uint16 or float (float is converted to 16 bits
            relative to its maximum before demosaicing, as polanalyser does; the result is
            scaled back).
        pattern: ``"IMX250MZR"`` (mono) or ``"IMX250MYR"`` (colour).
        method: demosaicing, ``"bilinear"`` (default), ``"vng"`` (uint8 only) or ``"ea"``.

    Returns:
        float32 (s0, s1, s2) in the pixel's camera Stokes frame, s0 = (I0 + I45 + I90 +
        I135) / 2 in raw units (polanalyser's ``calcStokes`` scaling): ``(H, W, 3)`` for the
        mono sensor, ``(H, W, 3, 3)`` = (colour R, G, B; Stokes) for the colour one.
    """
    _check_pattern(pattern)
    if method not in METHODS:
        raise ValueError(f"method: unknown demosaicing {method!r} (known: {list(METHODS)})")
    raw = np.asarray(raw)
    check_mosaic_shape(raw.shape, pattern)
    if raw.dtype.kind == "f":
        if not np.isfinite(raw).all() or raw.min() < 0:
            raise ValueError("raw: float mosaics must be finite and >= 0")
        if raw.max() == 0:
            shape = raw.shape + ((3,) if pattern == "IMX250MZR" else (3, 3))
            return np.zeros(shape, np.float32)
    elif raw.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"raw: expected uint8, uint16 or float, got {raw.dtype}")
    if method == "vng" and raw.dtype != np.uint8:
        raise ValueError(
            f"method: 'vng' demosaicing needs a uint8 mosaic (OpenCV), not {raw.dtype}"
        )
    pa = _polanalyser()
    mono = pattern == "IMX250MZR"
    suffix = {"bilinear": "", "vng": "_VNG", "ea": "_EA"}[method]
    code = getattr(pa, ("COLOR_PolarMono" if mono else "COLOR_PolarRGB") + suffix)
    images = pa.demosaicing(raw, code)
    stokes = pa.calcStokes(images, np.deg2rad(_POLANALYSER_ANGLES_DEG))
    if not mono:
        stokes = stokes[..., ::-1, :]  # OpenCV's B, G, R → R, G, B
    return np.ascontiguousarray(stokes, dtype=np.float32)


def _dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """Chebyshev dilation of an ``(H, W)`` bool mask by ``radius`` pixels."""
    if radius <= 0:
        return mask.copy()
    h, w = mask.shape
    padded = np.pad(mask, radius)
    out = np.zeros_like(mask)
    for dr in range(2 * radius + 1):
        for dc in range(2 * radius + 1):
            out |= padded[dr : dr + h, dc : dc + w]
    return out


def observed_mask(
    raw: Any, pattern: str = "IMX250MZR", white_level: float | None = None, method: str = "bilinear"
) -> np.ndarray:
    """Which demosaiced Stokes components carry information: ``(H, W, C, 4)`` bool.

    s3 is never observed by a DoFP sensor (False everywhere). s0, s1, s2 are False at every
    pixel whose demosaicing support (the raw neighbours it is interpolated from) holds a
    saturated raw value, ``raw >= white_level`` (default: the dtype's maximum; float: no
    saturation). C = 1 (mono) or 3 (colour).
    """
    _check_pattern(pattern)
    raw = np.asarray(raw)
    check_mosaic_shape(raw.shape, pattern)
    if white_level is None:
        white_level = np.iinfo(raw.dtype).max if raw.dtype.kind in "ui" else np.inf
    saturated = _dilate(raw >= white_level, _SUPPORT_RADIUS[(pattern, method)])
    channels = len(pattern_channels(pattern))
    mask = np.zeros(raw.shape + (channels, 4), bool)
    mask[..., :3] = ~saturated[:, :, None, None]
    return mask


def raw_image_to_stokes(
    path: str | os.PathLike,
    pattern: str,
    *,
    white_level: float | None = None,
    exposure: float = 1.0,
    method: str = "bilinear",
) -> tuple[np.ndarray, np.ndarray]:
    """Read a raw mosaic file → (Stokes ``(H, W, C, 4)`` float32, mask ``(H, W, C, 4)`` bool).

    Stokes values are divided by ``white_level · exposure`` (``white_level`` default: the
    file's dtype maximum), so an unpolarized pixel at full scale has s0 = 2 / exposure; with a
    simulated capture's white level and exposure (data_gen.capture) this is the renderer's
    radiance scale. s3 is 0 and masked out; saturated pixels are masked (:func:`observed_mask`).
    """
    from nesp_s2l2.io.raw import read_raw

    raw = read_raw(path)
    try:
        check_mosaic_shape(raw.shape, pattern, str(path))
    except ValueError as exc:
        raise ValueError(f"{exc} (sensor {pattern})") from None
    if white_level is None:
        white_level = float(np.iinfo(raw.dtype).max)
    if not white_level > 0 or not exposure > 0:
        raise ValueError(
            f"{path}: white_level and exposure must be > 0, got {white_level}, {exposure}"
        )
    linear = raw_to_stokes(raw, pattern, method)
    if linear.ndim == 3:
        linear = linear[:, :, None, :]
    stokes = np.zeros(linear.shape[:3] + (4,), np.float32)
    stokes[..., :3] = linear / np.float32(white_level * exposure)
    return stokes, observed_mask(raw, pattern, white_level, method)
