"""Where a frame seam shows in a test view, chosen from the ground truth alone: the image column
whose rays cross the world horizon (d_z changes sign) where the light there is most polarized,
and the horizontal test view with the most polarized crossing."""

from __future__ import annotations

import numpy as np
import torch

from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.types import View

__all__ = ["seam_column", "pick_view"]


def seam_column(directions: torch.Tensor, gt: np.ndarray) -> int:
    """``directions`` ``(H, W, 3)`` ray directions, ``gt`` ``(H, W, C, 4)`` Stokes.

    The column that crosses the horizon (world z of the ray changes sign) where the ground
    truth is most polarized at the crossing: where a frame seam is most visible. Chosen from
    the ground truth only."""
    dz = directions[..., 2].numpy()
    best, best_col = -1.0, dz.shape[1] // 2
    for c in range(dz.shape[1]):
        rows = np.nonzero(np.diff(np.sign(dz[:, c])) != 0)[0]
        if not len(rows):
            continue
        r = int(rows[0])
        lin = float(np.square(gt[r : r + 2, c, :, 1:3]).sum(-1).mean())
        if lin > best:
            best, best_col = lin, c
    return best_col


def pick_view(views: list[View], max_elevation_deg: float = 1.0) -> int:
    """Index of the test view whose ground truth is most polarized at the horizon crossing
    (ground truth only), among views whose cameras look about horizontally."""
    best, best_i = -1.0, 0
    for i, v in enumerate(views):
        fwd = -torch.as_tensor(v.c2w, dtype=torch.float64)[:3, 2]
        if abs(float(torch.asin(fwd[2].clamp(-1, 1)))) > np.radians(max_elevation_deg):
            continue
        d = view_rays(v).directions.reshape(v.height, v.width, 3)
        gt = np.asarray(v.stokes, dtype=np.float32)
        c = seam_column(d, gt)
        rows = np.nonzero(np.diff(np.sign(d[:, c, 2].numpy())) != 0)[0]
        r = int(rows[0]) if len(rows) else v.height // 2
        lin = float(np.square(gt[r : r + 2, c, :, 1:3]).sum(-1).mean())
        if lin > best:
            best, best_i = lin, i
    return best_i
