"""A real capture's own noise ceiling: how far its polarizer-angle images are from the Malus fit
of their angles, and the s0 PSNR a perfect model could score against them.

With the four angles 0°, 45°, 90°, 135° a pixel's intensities I_θ = ½ (s0 + s1 cos 2θ +
s2 sin 2θ) + n_θ fit Malus's law up to one residual direction: the least-squares residual of
each image is ±r with r = (I0 − I45 + I90 − I135) / 4. For noise n_θ independent between the
images with variance σ², var(r) = σ² / 4, and the measured s0 = ΣI / 2 (the angles reader's,
:mod:`nesp_s2l2.data.formats.angles`) has noise variance σ² = 4 var(r): the mean square error a
model that predicts the true s0 exactly still scores against the measurement. So the ceiling is
s0 PSNR = −10 log10(4 mean r²) (peak 1, the project's metric). Correlated noise (JPEG blocks, a
polarizer that is not ideal) makes it an estimate, not a bound. ``scripts/real_capture_noise.py``
is the command line (docs/real_capture.md).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from nesp_s2l2.data.formats.angles import linearize, read_picture

__all__ = ["ANGLES", "malus_noise_ceiling"]

ANGLES = (0, 45, 90, 135)


def _angle_path(root: Path, angle: int, view: str) -> Path:
    folder = root / f"I-{angle:02d}"
    hits = sorted(folder.glob(f"{view}.*"))
    if not hits:
        raise FileNotFoundError(f"{folder}: no image of view {view!r} at {angle}°")
    return hits[0]


def _linear(path: Path, response: str) -> np.ndarray:
    """``(H, W, C)`` float64 linear values of one image (integer codes scaled to [0, 1])."""
    code = read_picture(path)
    if np.issubdtype(code.dtype, np.integer):
        return linearize(code.astype(np.float64) / np.iinfo(code.dtype).max, response)
    return code.astype(np.float64)


def malus_noise_ceiling(
    root: str | os.PathLike, views: list[str], response: str = "srgb"
) -> dict[str, float]:
    """The Malus residual and noise ceiling of ``views`` (names, e.g. ``"000"``) of an
    ``I-00/ I-45/ I-90/ I-135/`` capture at ``root``, with the camera ``response`` undone
    (``srgb`` | ``linear`` | ``gamma:<γ>``); pooled over every pixel and colour.

    Returns ``residual_rms`` (r), ``residual_rel`` (r ÷ the RMS of s0), ``s0_noise_rmse``
    (2 r_rms) and ``s0_psnr_ceiling`` (dB)."""
    root = Path(root)
    sq = s0_sq = 0.0
    n = 0
    for view in views:
        i0, i45, i90, i135 = (_linear(_angle_path(root, a, view), response) for a in ANGLES)
        r = (i0 - i45 + i90 - i135) / 4.0
        s0 = (i0 + i45 + i90 + i135) / 2.0
        sq += float(np.square(r).sum())
        s0_sq += float(np.square(s0).sum())
        n += r.size
    if not n:
        raise ValueError("views: none given")
    mean_sq = sq / n
    return {
        "residual_rms": math.sqrt(mean_sq),
        "residual_rel": math.sqrt(mean_sq) / math.sqrt(s0_sq / n),
        "s0_noise_rmse": 2.0 * math.sqrt(mean_sq),
        "s0_psnr_ceiling": math.inf if mean_sq == 0 else -10.0 * math.log10(4.0 * mean_sq),
    }
