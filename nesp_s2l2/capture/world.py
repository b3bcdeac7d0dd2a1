"""World frames of recovered cameras: similarity transforms, levelling, alignment, scene boxes.

Structure-from-motion recovers cameras up to a similarity: its world's orientation, origin and
scale are arbitrary. Our datasets' world has an up axis, +z (the Duff frame and the orbit
renders use it, docs/conventions.md), so :func:`world_transform` levels a recovered world:

- ``auto``: the cameras' mean up vector (the OpenGL +y column of each camera-to-world) becomes
  +z, by the smallest rotation taking one to the other — as nerfstudio's
  ``auto_orient_and_center_poses`` with ``method="up"`` (nerfstudio/cameras/camera_utils.py)
  does; right for captures whose cameras are held roughly level (an orbit, a walk around);
- ``+x, -x, +y, -y, +z, -z``: that axis of the recovered world is up (known from elsewhere);
- then recentred and scaled: the scene box's centre (:func:`scene_box`, from the sparse points)
  moves to the origin and the cameras' median distance from it becomes
  :data:`CAMERA_DISTANCE` (the camera radius of the synthetic presets, so an experiment config
  tuned on them sees the same scale: volume rendering's σ·δ depends on it);
- ``none``: the recovered world as it comes (identity).

:func:`mean_up` and :func:`rotation_between` live in :mod:`nesp_s2l2.data.poses` (the dataset
option ``data.world: level`` levels a world with them too) and are re-exported here.

A similarity ``(s, R, t)`` maps a world point x to s·R·x + t; a camera-to-world (OpenGL)
``[C | c]`` to ``[R·C | s·R·c + t]`` (:func:`transform_c2w`). :func:`umeyama` fits one
between two point sets (least squares, Umeyama 1991), used to compare recovered cameras with
true ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nesp_s2l2.data.poses import mean_up, rotation_between

__all__ = [
    "UP_CHOICES",
    "CAMERA_DISTANCE",
    "Similarity",
    "rotation_between",
    "mean_up",
    "transform_c2w",
    "umeyama",
    "scene_box",
    "world_transform",
]

UP_CHOICES = ("auto", "+x", "-x", "+y", "-y", "+z", "-z", "none")
CAMERA_DISTANCE = 4.0
_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Similarity:
    """x ↦ scale · rotation · x + translation (rotation ``(3, 3)``, translation ``(3,)``)."""

    scale: float
    rotation: np.ndarray
    translation: np.ndarray

    @staticmethod
    def identity() -> Similarity:
        return Similarity(1.0, np.eye(3), np.zeros(3))

    def matrix(self) -> np.ndarray:
        """``(4, 4)`` homogeneous matrix [s·R | t]."""
        m = np.eye(4)
        m[:3, :3] = self.scale * self.rotation
        m[:3, 3] = self.translation
        return m

    def apply(self, points: np.ndarray) -> np.ndarray:
        """``(..., 3)`` world points → transformed ``(..., 3)``."""
        return self.scale * np.asarray(points) @ self.rotation.T + self.translation

    def then(self, other: Similarity) -> Similarity:
        """``other ∘ self`` (first this one, then ``other``)."""
        return Similarity(
            self.scale * other.scale,
            other.rotation @ self.rotation,
            other.scale * other.rotation @ self.translation + other.translation,
        )


def transform_c2w(c2ws: np.ndarray, sim: Similarity) -> np.ndarray:
    """``(..., 4, 4)`` camera-to-world matrices in the world moved by ``sim`` (rotation part
    rotated, centres mapped; cameras stay orthonormal)."""
    c2ws = np.asarray(c2ws, np.float64)
    out = c2ws.copy()
    out[..., :3, :3] = sim.rotation @ c2ws[..., :3, :3]
    out[..., :3, 3] = sim.apply(c2ws[..., :3, 3])
    return out


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = True) -> Similarity:
    """The similarity minimizing Σ‖dst_i − (s·R·src_i + t)‖² over ``(N, 3)`` point pairs
    (Umeyama 1991: SVD of the cross-covariance, det-corrected so R is a rotation)."""
    src, dst = np.asarray(src, np.float64), np.asarray(dst, np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3 or len(src) < 3:
        raise ValueError(f"umeyama: need two (N >= 3, 3) point sets, got {src.shape}, {dst.shape}")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    u, sig, vt = np.linalg.svd(xd.T @ xs / len(src))
    d = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        d[2] = -1
    rotation = u @ np.diag(d) @ vt
    var_s = (xs**2).sum() / len(src)
    scale = float((sig * d).sum() / var_s) if with_scale else 1.0
    return Similarity(scale, rotation, mu_d - scale * rotation @ mu_s)


def scene_box(
    points: np.ndarray, percentiles: tuple[float, float] = (2.0, 98.0), margin: float = 0.1
) -> np.ndarray:
    """``(2, 3)`` box [[min], [max]] around ``(N, 3)`` sparse points: per axis the given
    percentiles (robust to stray points), each side grown by ``margin`` of the box's size."""
    points = np.asarray(points, np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 4:
        raise ValueError(f"scene box: need at least 4 sparse points, got {len(points)}")
    lo, hi = np.percentile(points, percentiles, axis=0)
    size = np.maximum(hi - lo, 1e-6 * max(float((hi - lo).max()), 1e-12))
    return np.stack((lo - margin * size, hi + margin * size))


def world_transform(c2ws: np.ndarray, points: np.ndarray, up: str) -> Similarity:
    """The similarity that levels, recentres and scales a recovered world (module docstring)
    for ``up`` in :data:`UP_CHOICES`; ``c2ws`` ``(N, 4, 4)`` OpenGL, ``points`` ``(P, 3)``."""
    if up not in UP_CHOICES:
        raise ValueError(f"--up: unknown choice {up!r} (known: {', '.join(UP_CHOICES)})")
    if up == "none":
        return Similarity.identity()
    c2ws = np.asarray(c2ws, np.float64)
    if up == "auto":
        up_vector = mean_up(c2ws)
    else:
        up_vector = np.zeros(3)
        up_vector[_AXES[up[1]]] = 1.0 if up[0] == "+" else -1.0
    level = Similarity(1.0, rotation_between(up_vector, np.array([0.0, 0.0, 1.0])), np.zeros(3))
    box = scene_box(level.apply(points))
    centre = box.mean(0)
    distance = np.median(np.linalg.norm(level.apply(c2ws[:, :3, 3]) - centre, axis=1))
    if not distance > 0:
        raise ValueError("the recovered cameras all sit at the scene centre: cannot scale")
    scale = CAMERA_DISTANCE / float(distance)
    return level.then(Similarity(scale, np.eye(3), -scale * centre))
