"""Writing LLFF's ``poses_bounds.npy`` rows, as LLFF's ``imgs2poses`` writes them (NeSpoF's copy:
``utils/poses/pose_utils.py``, ``load_save_pose``): from COLMAP's OpenCV camera-to-world
[right, down, forward] to ``[c[:, 1], c[:, 0], -c[:, 2], t, hwf]`` ("must switch to [-u, r, -t]
from [r, -u, t]"), then the near and far depth bounds. Used by the NeISF and NeSpoF writers;
the readers go through :mod:`nesp_s2l2.data.formats.llff` instead (they must not share the
convention under test).
"""

from __future__ import annotations

import numpy as np
import torch

from nesp_s2l2.data.rays import opencv_to_opengl
from nesp_s2l2.data.types import View

__all__ = ["poses_bounds_row", "depth_range", "hwf_focal"]


def poses_bounds_row(
    c2w_opengl: torch.Tensor,
    scale: float,
    hwf: tuple[float, float, float],
    near_far: tuple[float, float],
) -> np.ndarray:
    """One ``(17,)`` row: OpenGL ``c2w`` ``(4, 4)``, its position times ``scale``, ``hwf`` =
    (height, width, focal), ``near_far``."""
    cv = opencv_to_opengl(c2w_opengl.to(torch.float64)).numpy()  # [right, down, forward]
    pose = np.stack([cv[:3, 1], cv[:3, 0], -cv[:3, 2], scale * cv[:3, 3], np.array(hwf)], 1)
    return np.concatenate([pose.ravel(), np.array(near_far)])


def depth_range(c2w: np.ndarray, box: np.ndarray) -> tuple[float, float]:
    """(near, far): the depth range of the 8 corners of ``box`` ``(2, 3)`` along the view of
    OpenGL ``c2w`` ``(4, 4)``, near kept positive."""
    corners = np.array(
        [[box[i, 0], box[j, 1], box[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    )
    forward = -c2w[:3, 2]
    depth = (corners - c2w[:3, 3]) @ forward
    far = float(depth.max())
    return max(float(depth.min()), 1e-3 * far), far


def hwf_focal(view: View, layout: str) -> float:
    """The focal length of ``view`` for LLFF's hwf column, which holds one focal and puts the
    principal point at (W/2, H/2); a one-line ValueError naming the view and ``layout`` for
    lens distortion, non-square pixels or an off-centre principal point."""
    intr = view.camera_intrinsics()
    w, h = view.width, view.height
    where = f"view {view.name!r}"
    if intr.distorted:
        raise ValueError(f"{where}: {layout} has no lens distortion, got {intr.distortion}")
    if abs(intr.fl_x - intr.fl_y) > 1e-9 * intr.fl_x:
        raise ValueError(
            f"{where}: {layout} needs square pixels, got fl_x {intr.fl_x}, fl_y {intr.fl_y}"
        )
    if abs(intr.cx - 0.5 * w) > 1e-9 * w or abs(intr.cy - 0.5 * h) > 1e-9 * h:
        raise ValueError(
            f"{where}: {layout} puts the principal point at the image centre "
            f"({0.5 * w}, {0.5 * h}), got ({intr.cx}, {intr.cy})"
        )
    return float(intr.fl_x)
