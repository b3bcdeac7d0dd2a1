"""Rotation matrices and direction sets (plain torch, float64 default): axis rotations, random
rotations uniform on SO(3), spherical Fibonacci directions.

Rotations act on column vectors; a frame ``F`` (columns x, y, z) rotated by ``R`` is ``R @ F``.
"""

from __future__ import annotations

import math

import torch

__all__ = [
    "rot_x",
    "rot_y",
    "rot_z",
    "axis_angle_matrix",
    "random_rotations",
    "spherical_fibonacci",
]


def _as_tensor(angle: torch.Tensor | float, dtype: torch.dtype) -> torch.Tensor:
    if isinstance(angle, torch.Tensor):
        return angle
    return torch.tensor(angle, dtype=dtype)


def _matrix(rows: list[list[torch.Tensor]]) -> torch.Tensor:
    return torch.stack([torch.stack(r, dim=-1) for r in rows], dim=-2)


def rot_x(angle: torch.Tensor | float, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Right-handed rotation about world x by ``angle`` (radians): ``(...)`` → ``(..., 3, 3)``."""
    a = _as_tensor(angle, dtype)
    c, s, o, i = torch.cos(a), torch.sin(a), torch.zeros_like(a), torch.ones_like(a)
    return _matrix([[i, o, o], [o, c, -s], [o, s, c]])


def rot_y(angle: torch.Tensor | float, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Right-handed rotation about world y (z turns towards x): ``(...)`` → ``(..., 3, 3)``."""
    a = _as_tensor(angle, dtype)
    c, s, o, i = torch.cos(a), torch.sin(a), torch.zeros_like(a), torch.ones_like(a)
    return _matrix([[c, o, s], [o, i, o], [-s, o, c]])


def rot_z(angle: torch.Tensor | float, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Right-handed rotation about world z (x turns towards y): ``(...)`` → ``(..., 3, 3)``."""
    a = _as_tensor(angle, dtype)
    c, s, o, i = torch.cos(a), torch.sin(a), torch.zeros_like(a), torch.ones_like(a)
    return _matrix([[c, -s, o], [s, c, o], [o, o, i]])


def axis_angle_matrix(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues: rotation by ``angle`` ``(...)`` about unit ``axis`` ``(..., 3)`` (broadcast)."""
    axis = axis / torch.linalg.vector_norm(axis, dim=-1, keepdim=True)
    axis, angle = torch.broadcast_tensors(axis, angle.unsqueeze(-1))
    angle = angle[..., 0]
    kx, ky, kz = axis.unbind(-1)
    o = torch.zeros_like(kx)
    k = _matrix([[o, -kz, ky], [kz, o, -kx], [-ky, kx, o]])
    eye = torch.eye(3, dtype=axis.dtype, device=axis.device)
    s = torch.sin(angle)[..., None, None]
    c = torch.cos(angle)[..., None, None]
    return eye + s * k + (1 - c) * (k @ k)


def spherical_fibonacci(n: int, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """``n`` near-uniform unit directions ``(n, 3)`` on the sphere (golden-angle spiral; none
    exactly at ±ẑ), computed in float64 and returned as ``dtype``."""
    if n < 1:
        raise ValueError(f"n: need at least one direction, got {n}")
    k = torch.arange(n, dtype=torch.float64) + 0.5
    z = 1 - 2 * k / n
    rho = torch.sqrt(torch.clamp(1 - z * z, min=0))
    phi = k * (math.pi * (3 - math.sqrt(5)))
    return torch.stack((rho * torch.cos(phi), rho * torch.sin(phi), z), dim=-1).to(dtype)


def random_rotations(count: int, seed: int = 0, include_identity: bool = True) -> torch.Tensor:
    """``(count, 3, 3)`` float64 rotations, uniform on SO(3) (unit quaternions from a normal
    distribution); the first is the identity when ``include_identity``."""
    if count < 1:
        raise ValueError(f"count: need at least one pose, got {count}")
    g = torch.Generator().manual_seed(seed)
    q = torch.randn(count, 4, generator=g, dtype=torch.float64)
    q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)
    if include_identity:
        q[0] = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=torch.float64)
    w, x, y, z = q.unbind(-1)
    rot = torch.stack(
        (
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ),
        dim=-1,
    )
    return rot.reshape(count, 3, 3)
