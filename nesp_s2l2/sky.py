"""Analytic polarized sky: single-scattering Rayleigh model, exact at any direction and frame.

For a viewing direction v (from the observer towards the sky; light propagates along −v)
and the sun direction s (towards the sun), the scattering angle γ has cos γ = v · s and

    s0 = I₀ (1 + cos²γ),   DoP = DoPmax · sin²γ / (1 + cos²γ),

linearly polarized perpendicular to the sun–view plane: the electric field oscillates along
e = s × v (|e| = sin γ). In a frame F (columns x, y, z with z = −v) the AoLP α satisfies
(cos α, sin α) ∝ (e·x, e·y), so with the unnormalized e:

    s1 = I₀ DoPmax ((e·x)² − (e·y)²),   s2 = I₀ DoPmax · 2 (e·x)(e·y),   s3 = 0.

This form has no angles and is smooth everywhere (including towards and away from the sun),
which makes it a ground truth for any grid and any frame field.
"""

from __future__ import annotations

import torch

from nesp_s2l2._checks import (
    array_function,
    broadcast_batch,
    check_direction,
    check_frame,
)

__all__ = ["rayleigh_sky"]


@array_function
def rayleigh_sky(
    view_dirs: torch.Tensor,
    frames: torch.Tensor,
    sun_dir: torch.Tensor,
    dop_max: float = 0.8,
    intensity: float = 1.0,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """Stokes vectors of a Rayleigh sky seen along ``view_dirs``, expressed in ``frames``.

    Args:
        view_dirs: ``(..., 3)`` directions from the observer into the sky (normalized
            internally). The light propagates along −view_dirs.
        frames: ``(..., 3, 3)`` frames (columns x, y, z) with z = −view_dirs, e.g.
            ``theta_phi_frame(-view_dirs)`` or camera frames.
        sun_dir: ``(3,)`` or ``(..., 3)`` direction towards the sun (normalized internally).
        dop_max: maximum degree of polarization (reached at γ = 90°), in [0, 1].
        intensity: I₀.

    Returns:
        ``(..., 4)`` Stokes vectors in ``frames`` (one channel; add a channel axis as needed).
    """
    check_direction("view_dirs", view_dirs, validate)
    check_direction("sun_dir", sun_dir, validate)
    check_frame("frames", frames, validate)
    if not 0.0 <= dop_max <= 1.0:
        raise ValueError(f"dop_max: must lie in [0, 1], got {dop_max}")
    broadcast_batch({"view_dirs": (view_dirs, 1), "frames": (frames, 2), "sun_dir": (sun_dir, 1)})
    v = view_dirs / torch.linalg.vector_norm(view_dirs, dim=-1, keepdim=True)
    s = sun_dir / torch.linalg.vector_norm(sun_dir, dim=-1, keepdim=True)
    s, v = torch.broadcast_tensors(s, v)
    cos_g = (v * s).sum(-1)
    e = torch.linalg.cross(s, v, dim=-1)
    ex = (e * frames[..., :, 0]).sum(-1)
    ey = (e * frames[..., :, 1]).sum(-1)
    s0 = intensity * (1 + cos_g * cos_g)
    s1 = intensity * dop_max * (ex * ex - ey * ey)
    s2 = intensity * dop_max * 2 * ex * ey
    s0, s1, s2 = torch.broadcast_tensors(s0, s1, s2)
    return torch.stack((s0, s1, s2, torch.zeros_like(s0)), dim=-1)
