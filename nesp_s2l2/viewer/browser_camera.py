"""Browser camera poses ↔ dataset cameras.

The browser (viser) reports a camera as a camera-to-world rotation in OpenCV axes (x right,
y down, z forward), a position and a vertical field of view; our :class:`View` holds an
OpenGL camera-to-world (x right, y up, z back) and a horizontal field of view
(docs/conventions.md). :func:`nesp_s2l2.data.rays.opencv_to_opengl` converts between the two.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from nesp_s2l2.data.rays import opencv_to_opengl
from nesp_s2l2.data.types import View

__all__ = ["camera_view", "view_pose", "nearest_view", "level_size"]


def level_size(pixels: int, aspect: float) -> tuple[int, int]:
    """(width, height) of about ``pixels``² pixels with ``width / height ≈ aspect``."""
    if pixels < 1 or not aspect > 0:
        raise ValueError(f"level: need pixels >= 1 and aspect > 0, got {pixels}, {aspect}")
    root = math.sqrt(aspect)
    return max(1, round(pixels * root)), max(1, round(pixels / root))


def camera_view(
    rotation: np.ndarray,
    position: np.ndarray,
    fov_y: float,
    width: int,
    height: int,
    name: str = "viewer",
) -> View:
    """The :class:`View` of a browser camera: ``rotation`` ``(3, 3)`` camera-to-world in OpenCV
    axes, ``position`` ``(3,)``, vertical field of view ``fov_y`` (radians), square pixels."""
    c2w = torch.eye(4, dtype=torch.float64)
    c2w[:3, :3] = torch.as_tensor(np.asarray(rotation, dtype=np.float64))
    c2w[:3, 3] = torch.as_tensor(np.asarray(position, dtype=np.float64))
    fov_x = 2.0 * math.atan(math.tan(0.5 * fov_y) * width / height)
    return View(name, opencv_to_opengl(c2w).float(), width, height, fov_x)


def view_pose(view: View) -> tuple[np.ndarray, np.ndarray, float]:
    """(rotation ``(3, 3)`` camera-to-world in OpenCV axes, position ``(3,)``, vertical field
    of view in radians) of a dataset camera: the browser camera that sees what it sees."""
    c2w = opencv_to_opengl(torch.as_tensor(view.c2w, dtype=torch.float64)).numpy()
    fl_y = view.camera_intrinsics().fl_y
    return c2w[:3, :3].copy(), c2w[:3, 3].copy(), 2.0 * math.atan(0.5 * view.height / fl_y)


def nearest_view(views: list[View], rotation: np.ndarray, position: np.ndarray) -> int:
    """Index of the view nearest a camera pose: least distance between the camera centres
    plus ``r · (1 − cos)`` of the angle between the viewing directions, ``r`` the views'
    mean distance from their centroid (so a turned camera at the same place is farther)."""
    if not views:
        raise ValueError("views: need at least one view")
    c2w = torch.stack([torch.as_tensor(v.c2w, dtype=torch.float64) for v in views]).numpy()
    centres = c2w[:, :3, 3]
    forwards = -c2w[:, :3, 2]
    scale = float(np.linalg.norm(centres - centres.mean(0), axis=-1).mean()) or 1.0
    forward = np.asarray(rotation, dtype=np.float64)[:, 2]
    cost = np.linalg.norm(centres - np.asarray(position, dtype=np.float64), axis=-1)
    cost = cost + scale * (1.0 - forwards @ forward)
    return int(np.argmin(cost))
