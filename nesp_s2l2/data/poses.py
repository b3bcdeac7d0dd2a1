"""Camera poses: OpenGL camera-to-world matrices (columns right, up, back, position; the camera
looks along −back), the convention of our ``transforms.json`` and of Blender/NeRF datasets;
and the rotations that level a world of such cameras (:func:`mean_up`, :func:`rotation_between`:
``data.world: level`` and the capture pipeline's ``--up auto``)."""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["look_at", "mean_up", "rotation_between"]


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


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation ``(3, 3)`` taking direction ``a`` to direction ``b`` (float64);
    for opposite directions a half turn about an axis perpendicular to both."""
    a = np.asarray(a, np.float64) / np.linalg.norm(a)
    b = np.asarray(b, np.float64) / np.linalg.norm(b)
    v, c = np.cross(a, b), float(a @ b)
    if c < -1 + 1e-12:
        axis = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1 + c)


def mean_up(c2ws: np.ndarray, source: str = "--up auto", remedy: str = "give --up") -> np.ndarray:
    """Unit mean of the cameras' up vectors (OpenGL +y column) of ``(N, 4, 4)`` c2w; a
    one-line ValueError ``"<source>: ... (no mean up); <remedy>"`` when they cancel out."""
    up = np.asarray(c2ws)[:, :3, 1].mean(0)
    norm = np.linalg.norm(up)
    if norm < 1e-6:
        raise ValueError(f"{source}: the cameras' up vectors cancel out (no mean up); {remedy}")
    return up / norm
