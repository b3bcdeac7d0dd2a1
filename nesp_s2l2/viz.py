"""PNG/GIF visualizations of Stokes images.

Every function takes a Stokes image ``(H, W, C, 4)`` (numpy or torch; ``[..., k]`` = s_k in
some frame, row 0 at the top; C colour channels, e.g. R, G, B) and returns an ``(H, W, 3)``
uint8 RGB image:

- :func:`s0_image` — s0 tone-mapped (exposure from the 99th percentile, then sRGB gamma);
  RGB when C = 3, grey otherwise;
- :func:`dop_image` — degree of polarization in [0, 1] (``magma``);
- :func:`aolp_image` — angle of linear polarization as hue (0 and π the same colour),
  value = DoLP, so unpolarized pixels are black;
- :func:`component_image` — s1, s2 or s3 (divided by s0 by default) with a diverging
  colormap (``RdBu_r``: red positive, blue negative, white 0);
- :func:`diverging_image` — any signed ``(H, W)`` map with that colormap (e.g. differences).

DoP and AoLP are computed from the channel-averaged Stokes vector (AoLP depends on the
frame the image is expressed in; DoP does not). :func:`stokes_panel` lays out s0 | DoP | AoLP
| s1 | s2 side by side; :func:`save_png` and :func:`write_gif` write files atomically.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from nesp_s2l2.io.atomic import atomic_path

__all__ = [
    "s0_image",
    "dop_image",
    "aolp_image",
    "component_image",
    "diverging_image",
    "stokes_panel",
    "save_png",
    "save_stokes_panel",
    "write_gif",
    "PANEL_ORDER",
]

PANEL_ORDER = ("s0", "dop", "aolp", "s1", "s2")


def _as_stokes(stokes: object) -> np.ndarray:
    arr = stokes.detach().cpu().numpy() if hasattr(stokes, "detach") else np.asarray(stokes)
    if arr.ndim != 4 or arr.shape[-1] != 4:
        raise ValueError(f"stokes: expected shape (H, W, C, 4), got {tuple(arr.shape)}")
    return arr.astype(np.float64, copy=False)


def _to_uint8(rgb: np.ndarray) -> np.ndarray:
    return (np.clip(rgb, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def _srgb(linear: np.ndarray) -> np.ndarray:
    linear = np.clip(linear, 0.0, None)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1 / 2.4) - 0.055)


def _colormap(name: str, values: np.ndarray) -> np.ndarray:
    from matplotlib import colormaps

    return colormaps[name](np.clip(values, 0.0, 1.0))[..., :3]


def s0_image(stokes: object, exposure: float | None = None) -> np.ndarray:
    """Tone-mapped s0: ``(H, W, C, 4)`` → ``(H, W, 3)`` uint8.

    Args:
        exposure: multiplier applied to s0 before the sRGB curve; default 1 / (99th
            percentile of s0), so the image is bright without clipping most pixels.
    """
    arr = _as_stokes(stokes)
    s0 = arr[..., 0]
    rgb = s0 if s0.shape[-1] == 3 else np.repeat(s0.mean(-1, keepdims=True), 3, axis=-1)
    if exposure is None:
        ref = float(np.percentile(rgb, 99)) if rgb.size else 0.0
        exposure = 1.0 / ref if ref > 0 else 1.0
    return _to_uint8(_srgb(rgb * exposure))


def _mean_stokes(arr: np.ndarray) -> np.ndarray:
    return arr.mean(axis=2)


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    out = np.zeros_like(num)
    np.divide(num, den, out=out, where=den > 0)
    return out


def dop_image(stokes: object, colormap: str = "magma") -> np.ndarray:
    """Degree of polarization of the channel-mean Stokes vector, [0, 1] → colormap."""
    s = _mean_stokes(_as_stokes(stokes))
    dop = _ratio(np.sqrt((s[..., 1:] ** 2).sum(-1)), s[..., 0])
    return _to_uint8(_colormap(colormap, dop))


def aolp_image(stokes: object, dolp_gain: float = 1.0) -> np.ndarray:
    """AoLP as hue (period π), brightness = min(1, dolp_gain · DoLP)."""
    import matplotlib.colors

    s = _mean_stokes(_as_stokes(stokes))
    dolp = _ratio(np.sqrt(s[..., 1] ** 2 + s[..., 2] ** 2), s[..., 0])
    angle = 0.5 * np.arctan2(s[..., 2], s[..., 1])  # (−π/2, π/2]
    hue = np.mod(angle, np.pi) / np.pi
    hsv = np.stack((hue, np.ones_like(hue), np.clip(dolp_gain * dolp, 0.0, 1.0)), axis=-1)
    return _to_uint8(matplotlib.colors.hsv_to_rgb(hsv))


def component_image(
    stokes: object,
    k: int,
    *,
    normalize: bool = True,
    scale: float | None = None,
    colormap: str = "RdBu_r",
) -> np.ndarray:
    """s_k (k = 1, 2, 3) of the channel-mean Stokes vector with a diverging colormap.

    Args:
        normalize: show s_k / s0 (in [−1, 1]); else s_k itself.
        scale: value mapped to the ends of the colormap; default 1 when normalized, else the
            99th percentile of |s_k|.
    """
    if k not in (1, 2, 3):
        raise ValueError(f"k: Stokes component must be 1, 2 or 3, got {k}")
    s = _mean_stokes(_as_stokes(stokes))
    value = _ratio(s[..., k], s[..., 0]) if normalize else s[..., k]
    if scale is None:
        scale = 1.0 if normalize else float(np.percentile(np.abs(value), 99)) or 1.0
    return diverging_image(value, scale, colormap)


def diverging_image(values: object, scale: float = 1.0, colormap: str = "RdBu_r") -> np.ndarray:
    """A signed map ``(H, W)`` → ``(H, W, 3)`` uint8: ``-scale`` … ``+scale`` onto the
    diverging ``colormap`` (white at 0), values beyond clipped."""
    arr = values.detach().cpu().numpy() if hasattr(values, "detach") else np.asarray(values)
    if scale <= 0:
        raise ValueError(f"scale: must be > 0, got {scale}")
    return _to_uint8(_colormap(colormap, 0.5 + 0.5 * arr.astype(np.float64) / scale))


def stokes_panel(
    stokes: object,
    panels: Sequence[str] = PANEL_ORDER,
    *,
    upscale: int = 1,
    gap: int = 2,
    exposure: float | None = None,
) -> np.ndarray:
    """Side-by-side panels (default s0 | DoP | AoLP | s1/s0 | s2/s0) as one uint8 image.

    Args:
        panels: any of ``"s0", "dop", "aolp", "s1", "s2", "s3"``.
        upscale: integer nearest-neighbour magnification (small renders).
        gap: white pixels between panels.
    """
    makers = {
        "s0": lambda s: s0_image(s, exposure),
        "dop": dop_image,
        "aolp": aolp_image,
        "s1": lambda s: component_image(s, 1),
        "s2": lambda s: component_image(s, 2),
        "s3": lambda s: component_image(s, 3),
    }
    unknown = [p for p in panels if p not in makers]
    if unknown:
        raise ValueError(f"panels: unknown {unknown}; choose from {sorted(makers)}")
    if upscale < 1:
        raise ValueError(f"upscale: must be >= 1, got {upscale}")
    arr = _as_stokes(stokes)
    images = [makers[p](arr) for p in panels]
    if upscale > 1:
        images = [im.repeat(upscale, axis=0).repeat(upscale, axis=1) for im in images]
    h = images[0].shape[0]
    spacer = np.full((h, gap, 3), 255, dtype=np.uint8)
    parts: list[np.ndarray] = []
    for i, im in enumerate(images):
        if i and gap:
            parts.append(spacer)
        parts.append(im)
    return np.concatenate(parts, axis=1)


def save_png(path: str | os.PathLike, image: np.ndarray) -> None:
    """Write an ``(H, W, 3)`` (or ``(H, W)``) uint8 image as PNG, atomically."""
    import imageio.v3 as iio

    with atomic_path(path) as tmp:
        iio.imwrite(tmp, np.asarray(image), extension=".png")


def save_stokes_panel(path: str | os.PathLike, stokes: object, **kwargs: object) -> None:
    """:func:`stokes_panel` written to ``path`` as PNG."""
    save_png(path, stokes_panel(stokes, **kwargs))  # type: ignore[arg-type]


def write_gif(
    path: str | os.PathLike, frames: Sequence[np.ndarray], fps: float = 10.0, loop: int = 0
) -> None:
    """Write uint8 frames ``(H, W, 3)`` (all one size) as an animated GIF, atomically."""
    import imageio.v3 as iio

    if not frames:
        raise ValueError("frames: need at least one frame")
    shapes = {np.shape(f) for f in frames}
    if len(shapes) != 1:
        raise ValueError(f"frames: all frames must have one shape, got {sorted(shapes)}")
    with atomic_path(path) as tmp:
        iio.imwrite(
            tmp,
            np.stack([np.asarray(f, dtype=np.uint8) for f in frames]),
            extension=".gif",
            duration=1000.0 / fps,
            loop=loop,
        )
