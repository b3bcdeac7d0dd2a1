"""The camera model: clean Stokes renders → what a polarization sensor records (pure numpy).

``capture.kind: stokes`` (default) keeps Mitsuba's per-pixel Stokes vectors (s0…s3) as the
data. ``capture.kind: dofp`` also simulates a division-of-focal-plane sensor (Sony IMX250MZR
mono or IMX250MYR colour; layouts and angle convention in :mod:`nesp_s2l2.data.dofp`):

1. each pixel sees I_θ = ½ (s0 + s1 cos 2θ + s2 sin 2θ) through its micro-polarizer (angle θ
   in the pixel's camera Stokes frame) and its colour filter (colour sensor; the mono sensor
   sees the mean of the rendered R, G, B);
2. mean photo-electrons = exposure · full_well · I_θ (``exposure`` 1 fills the well at
   I_θ = 1 in render units), Poisson shot noise, clipped at the full-well capacity;
3. Gaussian read noise (``read_noise`` electrons), gain full_well → 2^bits − 1 DN, rounding
   to integers, clipping to [0, 2^bits − 1]; a full well reads 2^bits − 1 (saturation is
   always the top code, so a reader can find it: ``raw >= white_level``).

The raw mosaic is written as a 16-bit PNG with the ``bits``-bit value shifted left by
16 − bits (the SDKs' MSB alignment; :mod:`nesp_s2l2.io.raw`), white level
(2^bits − 1) · 2^(16 − bits). Dividing a demosaiced raw Stokes image by white_level · exposure
gives back render units (:func:`nesp_s2l2.data.dofp.raw_image_to_stokes`).

Default sensor numbers are typical of IMX250 cameras' EMVA 1288 sheets (saturation capacity
≈ 10.5 ke⁻, temporal dark noise ≈ 2.3 e⁻, 12-bit ADC).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field

from nesp_s2l2.data.dofp import (
    PATTERNS,
    check_mosaic_shape,
    colour_filter,
    mono_stokes,
    polarizer_angles,
)
from nesp_s2l2.io.config import Schema

__all__ = ["CaptureConfig", "CAPTURE_KINDS", "simulate_dofp", "white_level", "capture_metadata"]

CAPTURE_KINDS = ("stokes", "dofp")


class CaptureConfig(Schema):
    """The ``capture:`` section of a dataset config.

    Attributes:
        kind: ``stokes`` (clean Stokes EXRs only) or ``dofp`` (also a raw mosaic per view).
        sensor: ``IMX250MZR`` (mono) or ``IMX250MYR`` (colour).
        exposure: fraction of the full well that I_θ = 1 (render units) fills.
        full_well: full-well capacity in electrons.
        read_noise: read-noise standard deviation in electrons.
        bits: ADC bits (values 0 … 2^bits − 1), 8 … 16.
        seed: noise seed; view i uses the generator seeded with (seed, i).
    """

    kind: Literal[CAPTURE_KINDS] = "stokes"
    sensor: Literal[PATTERNS] = "IMX250MZR"
    exposure: float = Field(1.0, gt=0)
    full_well: float = Field(10500.0, gt=0)
    read_noise: float = Field(2.3, ge=0)
    bits: int = Field(12, ge=8, le=16)
    seed: int = 0

    def size_problem(self, width: int, height: int) -> str | None:
        """Why a ``width`` × ``height`` render cannot be captured (None when it can)."""
        if self.kind != "dofp":
            return None
        try:
            check_mosaic_shape((height, width), self.sensor, "render size")
        except ValueError as exc:
            return str(exc)
        return None


def white_level(cfg: CaptureConfig) -> int:
    """The stored PNG value of a saturated pixel: (2^bits − 1) · 2^(16 − bits)."""
    return (2**cfg.bits - 1) << (16 - cfg.bits)


def capture_metadata(cfg: CaptureConfig) -> dict[str, Any]:
    """The ``capture`` block of transforms.json (what a loader needs to read the raws)."""
    return {**cfg.model_dump(), "white_level": white_level(cfg), "png_shift": 16 - cfg.bits}


def simulate_dofp(
    stokes: np.ndarray, cfg: CaptureConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """One raw DoFP capture of a clean Stokes image.

    Args:
        stokes: ``(H, W, C, 4)`` Stokes image in the camera frame, colours R, G, B (C = 3;
            the mono sensor uses their mean, the colour sensor the filter's channel).
        cfg: the sensor settings (``kind`` is not looked at).
        rng: noise source.

    Returns:
        (values ``(H, W)`` uint16 in [0, 2^bits − 1], saturated ``(H, W)`` bool: the full
        well or the ADC range was reached).
    """
    stokes = np.asarray(stokes, dtype=np.float64)
    if stokes.ndim != 4 or stokes.shape[-1] != 4 or stokes.shape[2] != 3:
        raise ValueError(f"stokes: expected (H, W, 3, 4) with R, G, B, got {stokes.shape}")
    h, w = stokes.shape[:2]
    check_mosaic_shape((h, w), cfg.sensor, f"capture of a {w}x{h} render")
    theta = polarizer_angles(cfg.sensor, h, w)
    colour = colour_filter(cfg.sensor, h, w)
    if colour is None:
        s = mono_stokes(stokes)[:, :, 0]  # (H, W, 4)
    else:
        s = np.take_along_axis(stokes, colour[:, :, None, None], axis=2)[:, :, 0]
    intensity = 0.5 * (s[..., 0] + s[..., 1] * np.cos(2 * theta) + s[..., 2] * np.sin(2 * theta))
    mean_electrons = cfg.exposure * cfg.full_well * np.clip(intensity, 0.0, None)
    electrons = np.minimum(rng.poisson(mean_electrons).astype(np.float64), cfg.full_well)
    well_full = electrons >= cfg.full_well
    electrons += rng.normal(0.0, cfg.read_noise, electrons.shape) if cfg.read_noise else 0.0
    top = 2**cfg.bits - 1
    dn = np.clip(np.rint(electrons * (top / cfg.full_well)), 0, top)
    dn[well_full] = top  # a full well reads full scale (the ADC range ends at the full well)
    return dn.astype(np.uint16), dn >= top
