"""Stokes-vector quantities: DoP, AoLP, ellipticity, physical-validity projection.

Stokes vectors are ``(..., 4)`` = (s0, s1, s2, s3) in some frame (columns x, y, z;
docs/conventions.md). DoP and ellipticity do not depend on the frame; AoLP is measured from the
frame's x axis towards y, in (−π/2, π/2]. All functions are differentiable with finite
gradients at zero polarization (safe square roots).
"""

from __future__ import annotations

import torch

from nesp_s2l2._checks import array_function, check_trailing

__all__ = [
    "safe_sqrt",
    "polarized_intensity",
    "degree_of_polarization",
    "degree_of_linear_polarization",
    "aolp",
    "ellipticity_angle",
    "project_physical",
]


def safe_sqrt(x: torch.Tensor) -> torch.Tensor:
    """sqrt(max(x, 0)) with gradient 0 (not inf) at x = 0."""
    positive = x > 0
    return torch.where(positive, torch.sqrt(torch.where(positive, x, torch.ones_like(x))), 0.0 * x)


def safe_divide(num: torch.Tensor, den: torch.Tensor) -> torch.Tensor:
    """num / den where den != 0, else 0; finite gradients everywhere."""
    nonzero = den != 0
    return torch.where(nonzero, num / torch.where(nonzero, den, torch.ones_like(den)), 0.0 * num)


@array_function
def polarized_intensity(stokes: torch.Tensor) -> torch.Tensor:
    """sqrt(s1² + s2² + s3²): ``(..., 4)`` → ``(...)``."""
    check_trailing("stokes", stokes, (4,), "(..., 4)")
    return safe_sqrt((stokes[..., 1:] ** 2).sum(-1))


@array_function
def degree_of_polarization(stokes: torch.Tensor) -> torch.Tensor:
    """DoP = sqrt(s1² + s2² + s3²) / s0 (0 where s0 = 0): ``(..., 4)`` → ``(...)``."""
    check_trailing("stokes", stokes, (4,), "(..., 4)")
    return safe_divide(safe_sqrt((stokes[..., 1:] ** 2).sum(-1)), stokes[..., 0])


@array_function
def degree_of_linear_polarization(stokes: torch.Tensor) -> torch.Tensor:
    """DoLP = sqrt(s1² + s2²) / s0 (0 where s0 = 0): ``(..., 4)`` → ``(...)``."""
    check_trailing("stokes", stokes, (4,), "(..., 4)")
    return safe_divide(safe_sqrt(stokes[..., 1] ** 2 + stokes[..., 2] ** 2), stokes[..., 0])


@array_function
def aolp(stokes: torch.Tensor) -> torch.Tensor:
    """Angle of linear polarization ½·atan2(s2, s1) in radians, from x towards y.

    ``(..., 4)`` → ``(...)``; 0 where s1 = s2 = 0.
    """
    check_trailing("stokes", stokes, (4,), "(..., 4)")
    return 0.5 * torch.atan2(stokes[..., 2], stokes[..., 1])


@array_function
def ellipticity_angle(stokes: torch.Tensor) -> torch.Tensor:
    """χ = ½·asin(s3 / sqrt(s1² + s2² + s3²)) in [−π/4, π/4]; 0 for unpolarized light."""
    check_trailing("stokes", stokes, (4,), "(..., 4)")
    ratio = safe_divide(stokes[..., 3], safe_sqrt((stokes[..., 1:] ** 2).sum(-1)))
    return 0.5 * torch.asin(ratio.clamp(-1.0, 1.0))


@array_function
def project_physical(stokes: torch.Tensor) -> torch.Tensor:
    """Nearest-in-spirit physically valid Stokes vector: s0 ≥ 0 and DoP ≤ 1.

    s0 is clamped at 0 and the polarized part (s1, s2, s3) is scaled down so that its norm
    does not exceed s0. ``(..., 4)`` → ``(..., 4)``.
    """
    check_trailing("stokes", stokes, (4,), "(..., 4)")
    s0 = stokes[..., :1].clamp_min(0.0)
    pol = stokes[..., 1:]
    norm = safe_sqrt((pol**2).sum(-1, keepdim=True))
    scale = torch.where(norm > s0, safe_divide(s0, norm), torch.ones_like(norm))
    return torch.cat((s0, pol * scale), dim=-1)
