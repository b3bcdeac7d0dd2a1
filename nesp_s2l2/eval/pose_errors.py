"""Recovered cameras against true ones: errors after a similarity alignment.

Structure from motion recovers a world only up to a similarity, so the recovered camera centres
are first aligned to the true ones (:func:`nesp_s2l2.capture.world.umeyama`, least squares over
the centres); then per camera

- rotation error: the angle of R_trueᵀ · (R_align · R_recovered), degrees;
- centre error: ‖c_true − (s·R_align·c_recovered + t)‖ as a percentage of the scene size
  (default: the largest distance between two true camera centres, the rig's extent).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from nesp_s2l2.capture.world import transform_c2w, umeyama

__all__ = ["rotation_angle_deg", "pose_errors"]


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees of the relative rotation between ``(..., 3, 3)`` rotations a and b."""
    rel = np.swapaxes(np.asarray(a), -1, -2) @ np.asarray(b)
    cos = (np.trace(rel, axis1=-2, axis2=-1) - 1.0) / 2.0
    skew = rel - np.swapaxes(rel, -1, -2)  # 2 sin(angle) [axis]x: precise near 0, unlike arccos
    sin = 0.5 * np.linalg.norm(
        np.stack([skew[..., 2, 1], skew[..., 0, 2], skew[..., 1, 0]]), axis=0
    )
    return np.degrees(np.arctan2(sin, cos))


def pose_errors(
    recovered_c2w: np.ndarray, true_c2w: np.ndarray, scene_size: float | None = None
) -> dict[str, Any]:
    """Errors of ``(N, 4, 4)`` recovered OpenGL camera-to-world matrices against the true
    ones (same cameras, same order), after aligning the recovered world by a similarity.

    Returns: ``rotation_deg_max/mean``, ``centre_pct_max/mean`` (percent of ``scene_size``),
    ``scene_size``, ``alignment_scale`` and per-camera arrays ``rotation_deg``, ``centre_pct``.
    """
    recovered, true = np.asarray(recovered_c2w, np.float64), np.asarray(true_c2w, np.float64)
    if recovered.shape != true.shape or recovered.ndim != 3 or len(recovered) < 3:
        raise ValueError(
            f"pose_errors: need two (N >= 3, 4, 4) sets, got {recovered.shape}, {true.shape}"
        )
    sim = umeyama(recovered[:, :3, 3], true[:, :3, 3])
    aligned = transform_c2w(recovered, sim)
    if scene_size is None:
        centres = true[:, :3, 3]
        scene_size = float(np.linalg.norm(centres[:, None] - centres[None], axis=-1).max())
    if not (scene_size > 0 and math.isfinite(scene_size)):
        raise ValueError(f"pose_errors: scene_size must be > 0, got {scene_size}")
    rot = rotation_angle_deg(true[:, :3, :3], aligned[:, :3, :3])
    centre = 100.0 * np.linalg.norm(aligned[:, :3, 3] - true[:, :3, 3], axis=1) / scene_size
    return {
        "rotation_deg_max": float(rot.max()),
        "rotation_deg_mean": float(rot.mean()),
        "centre_pct_max": float(centre.max()),
        "centre_pct_mean": float(centre.mean()),
        "scene_size": float(scene_size),
        "alignment_scale": sim.scale,
        "rotation_deg": rot,
        "centre_pct": centre,
    }
