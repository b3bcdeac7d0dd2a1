"""LLFF's ``poses_bounds.npy``, read as NeISF and NeSpoF read it.

The file holds one row of 17 numbers per image (LLFF, ``imgs2poses.py``; the copy NeSpoF ships
is ``utils/poses/pose_utils.py``, ``load_save_pose``): a 3 × 5 matrix written row-major, then
the near and far depth bounds. Its first four columns are a camera-to-world matrix whose rotation
columns point [down, right, back] in camera terms ("must switch to [-u, r, -t] from [r, -u, t]":
LLFF takes COLMAP's c2w, whose columns are [right, down, forward], and writes
``[c2w[:, 1], c2w[:, 0], -c2w[:, 2], position]``). The fifth column is (height, width, focal) in
pixels; the principal point is not stored, both loaders put it at (W/2, H/2).

Both NeISF (``mymodules/datasets.py``, ``NeISFDataset.load_data``) and NeSpoF
(``data/load_real.py``, ``load_real_data``) turn the columns into [right, up, back] =
``[c1, -c0, c2]``, the OpenGL camera-to-world of :class:`~nesp_s2l2.data.types.View`; so does
:func:`read_poses_bounds`. The writers (``neisf_export``, ``nespof_export``) go the other way
on their own, through COLMAP's OpenCV axes as LLFF does.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

__all__ = ["POSES_BOUNDS", "LLFFPoses", "read_poses_bounds", "frustum_bbox"]

POSES_BOUNDS = "poses_bounds.npy"


@dataclass
class LLFFPoses:
    """The contents of one ``poses_bounds.npy``.

    Attributes:
        c2w: ``(N, 4, 4)`` float64 OpenGL camera-to-world matrices ([right, up, back, position]).
        hwf: ``(N, 3)`` float64 (height, width, focal) per image, pixels.
        bounds: ``(N, 2)`` float64 (near, far) depth bounds per image (0, 0 where unused).
    """

    c2w: torch.Tensor
    hwf: np.ndarray
    bounds: np.ndarray

    def __len__(self) -> int:
        return int(self.c2w.shape[0])


def read_poses_bounds(path: Path) -> LLFFPoses:
    """Read ``path`` (an LLFF ``poses_bounds.npy``); ValueError naming the file on a bad
    shape, a non-finite entry or a non-positive height, width or focal length."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not found (LLFF poses_bounds.npy, N x 17)")
    try:
        arr = np.load(path, allow_pickle=False)
    except ValueError as exc:
        raise ValueError(f"{path}: not a numpy array file ({exc})") from exc
    if arr.ndim != 2 or arr.shape[1] != 17 or arr.shape[0] < 1:
        raise ValueError(
            f"{path}: poses_bounds must be N x 17 (a 3x5 pose|hwf matrix and near, far per "
            f"image), got shape {tuple(arr.shape)}"
        )
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        rows = sorted({int(r) for r in np.nonzero(~np.isfinite(arr))[0]})
        raise ValueError(f"{path}: non-finite values in rows {rows}")
    mats = arr[:, :15].reshape(-1, 3, 5)
    hwf = mats[:, :, 4].copy()
    bad = np.nonzero((hwf <= 0).any(axis=1))[0]
    if len(bad):
        i = int(bad[0])
        raise ValueError(
            f"{path}: row {i}: hwf (height, width, focal) must be positive, got {hwf[i].tolist()}"
        )
    down, right, back, position = (mats[:, :, k] for k in range(4))
    c2w = np.zeros((len(arr), 4, 4))
    c2w[:, :3, 0] = right
    c2w[:, :3, 1] = -down
    c2w[:, :3, 2] = back
    c2w[:, :3, 3] = position
    c2w[:, 3, 3] = 1.0
    rot = c2w[:, :3, :3]
    err = np.abs(rot.transpose(0, 2, 1) @ rot - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(rot)
    bad = np.nonzero((err > 1e-4) | (det < 0))[0]
    if len(bad):
        i = int(bad[0])
        raise ValueError(
            f"{path}: row {i}: the [down, right, back] columns are not a rotation "
            f"(|R^T R - I| = {err[i]:.3g}, det = {det[i]:.3g})"
        )
    return LLFFPoses(torch.from_numpy(c2w), hwf, arr[:, 15:17].copy())


def frustum_bbox(c2w: torch.Tensor, hwf: np.ndarray, bounds: np.ndarray) -> torch.Tensor | None:
    """``(2, 3)`` box around what the views see between their near and far bounds (the image
    corners and centre at both depths), or None when no view has bounds (near, far both 0).

    Args:
        c2w: ``(N, 4, 4)`` OpenGL camera-to-world.
        hwf: ``(N, 3)`` height, width, focal.
        bounds: ``(N, 2)`` near, far depths along the optical axis.
    """
    points = []
    for pose, (h, w, f), (near, far) in zip(c2w.numpy(), hwf, bounds, strict=True):
        if not far > near >= 0:
            continue
        corners = np.array([[u, v] for u in (-0.5 * w, 0.0, 0.5 * w) for v in (-0.5 * h, 0.5 * h)])
        for depth in (near, far):
            cam = np.stack(
                [corners[:, 0] * depth / f, -corners[:, 1] * depth / f, -np.full(6, depth)], -1
            )
            points.append(cam @ pose[:3, :3].T + pose[:3, 3])
    if not points:
        return None
    pts = np.concatenate(points)
    return torch.from_numpy(np.stack((pts.min(0), pts.max(0))))
