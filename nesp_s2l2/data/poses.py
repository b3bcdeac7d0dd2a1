"""Camera poses: OpenGL camera-to-world matrices (columns right, up, back, position; the camera
looks along −back), the convention of our ``transforms.json`` and of Blender/NeRF datasets."""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["look_at"]


def look_at(
    eye: np.ndarray | torch.Tensor,
    target: np.ndarray | torch.Tensor,
    up: np.ndarray | torch.Tensor | tuple[float, float, float] = (0.0, 0.0, 1.0),
) -> np.ndarray | torch.Tensor:
    """OpenGL camera-to-world ``(4, 4)`` of a camera at ``eye`` ``(3,)`` looking at ``target``.

    ``up`` is orthogonalized against the viewing direction; when the two are (nearly)
    parallel, the world axis least aligned with the view is used instead. float64; a torch
    ``eye`` gives a torch result, anything else numpy.
    """
    as_torch = isinstance(eye, torch.Tensor)
    eye, target, up = (
        np.asarray(v.detach().cpu() if isinstance(v, torch.Tensor) else v, dtype=np.float64)
        for v in (eye, target, up)
    )
    back = eye - target
    norm = np.linalg.norm(back)
    if norm == 0:
        raise ValueError(f"look_at: eye {eye.tolist()} equals target")
    back = back / norm
    right = np.cross(up, back)
    if np.linalg.norm(right) < 1e-6:
        alt = np.eye(3)[int(np.argmin(np.abs(back)))]
        right = np.cross(alt, back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, true_up, back, eye
    return torch.from_numpy(c2w) if as_torch else c2w
