"""The second stage of ``nesp-capture`` (:mod:`nesp_s2l2.capture.pipeline`): each raw frame
demosaiced into camera-frame Stokes and its observed mask, and the s0 image that SfM needs.

:func:`demosaic_frames` writes, per frame, ``images/<name>.exr`` (Stokes ``(H, W, C, 4)``, s3 =
0) and ``masks/<name>.npy`` (:func:`nesp_s2l2.data.dofp.raw_image_to_stokes`: s3 never
observed, saturated pixels masked), and optionally an 8-bit s0 image for SfM, tone-mapped by
:func:`tone_map_s0`: s0 / 2 relative to the white level (1 = an unpolarized full-well pixel),
raised to 1/2.2 (sRGB-like, lifting the shadows where SIFT finds most features).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from nesp_s2l2.capture.raw_folder import CaptureError, RawFrame
from nesp_s2l2.data.dofp import pattern_channels, raw_image_to_stokes
from nesp_s2l2.data.types import MONO
from nesp_s2l2.io.atomic import atomic_path
from nesp_s2l2.io.exr import write_stokes_exr

__all__ = ["TONE_MAP", "tone_map_s0", "demosaic_frames"]

#: What :func:`tone_map_s0` does, in words: part of the SfM fingerprint, so that changing the
#: tone map reruns SfM.
TONE_MAP = "s0/2 of white level, gamma 1/2.2, 8 bit"


def tone_map_s0(s0: np.ndarray) -> np.ndarray:
    """``(H, W)`` s0 in white-level units (2 = unpolarized full well) → uint8 for SfM."""
    x = np.clip(np.asarray(s0, np.float64) / 2.0, 0.0, 1.0) ** (1 / 2.2)
    return np.round(255.0 * x).astype(np.uint8)


def demosaic_frames(
    frames: list[RawFrame],
    sensor: str,
    white: float,
    dataset_dir: Path,
    s0_dir: Path | None,
    report: Callable[[int], None],
) -> None:
    """Demosaic ``frames`` of ``sensor`` (white level ``white``) into
    ``dataset_dir/images/<stem>.exr`` and ``dataset_dir/masks/<stem>.npy``, and, when
    ``s0_dir`` is given, their tone-mapped s0 into ``s0_dir/<stem>.png``; ``report(1)`` after
    each frame. A frame the DoFP path refuses is a :class:`CaptureError`."""
    channels = pattern_channels(sensor)
    names = ["" if c == MONO else c for c in channels]
    (dataset_dir / "images").mkdir()
    (dataset_dir / "masks").mkdir()
    for fr in frames:
        try:
            stokes, mask = raw_image_to_stokes(fr.path, sensor, white_level=white)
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
