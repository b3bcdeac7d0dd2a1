"""Analytic and synthetic environment-map sources on any grid."""

from __future__ import annotations

import torch

from nesp_s2l2.envmap.grids import PerspectiveCamera, grid
from nesp_s2l2.sky import rayleigh_sky

__all__ = ["DEFAULT_SUN", "sky_map", "uniform_up_cube"]

#: Default sun direction: 40° elevation, azimuth 30° (not aligned with any grid axis).
DEFAULT_SUN = (0.6634139, 0.3830222, 0.6427876)


def sky_map(
    fmt: str | PerspectiveCamera,
    res: int | None = None,
    sun_dir: tuple[float, float, float] = DEFAULT_SUN,
    dop_max: float = 0.8,
    colours: tuple[float, ...] = (0.6, 0.8, 1.0),
    ground: tuple[float, ...] | None = None,
) -> torch.Tensor:
    """The analytic Rayleigh sky (:func:`nesp_s2l2.sky.rayleigh_sky`) sampled exactly.

    Args:
        fmt: ``"equirect"``, ``"cubemap"`` or a camera; ``res`` its resolution.
        sun_dir: direction towards the sun.
        dop_max: maximum degree of polarization.
        colours: per-channel intensity I₀ (one channel each; default a bluish RGB sky).
        ground: per-channel s0 of an unpolarized ground below the horizon (viewing
            directions with z < 0); ``None`` (default): sky over the whole sphere. The ground
            makes the map discontinuous at the horizon (not band-limited), still exact.

    Returns:
        ``(*grid, C, 4)`` float64 Stokes parameters in the format's frames.
    """
    if isinstance(fmt, PerspectiveCamera):
        dirs, frames = fmt.grid()
    else:
        if res is None:
            raise ValueError(f"res: required for fmt={fmt!r}")
        dirs, frames = grid(fmt, res)
    one = rayleigh_sky(dirs, frames, torch.tensor(sun_dir, dtype=torch.float64), dop_max)
    scale = torch.tensor(colours, dtype=torch.float64)
    out = one[..., None, :] * scale[:, None]
    if ground is not None:
        if len(ground) != len(colours):
            raise ValueError(f"ground: need {len(colours)} values like colours, got {ground}")
        below = dirs[..., 2] < 0
        floor = torch.zeros(len(ground), 4, dtype=torch.float64)
        floor[:, 0] = torch.tensor(ground, dtype=torch.float64)
        out = torch.where(below[..., None, None], floor, out)
    return out


def uniform_up_cube(res: int, s0=(4.0, 4.0, 5.0), s1=(-4.0, -4.0, -5.0)) -> torch.Tensor:
    """Synthetic cubemap whose up face is uniformly (s0, s1, 0, 0) in its camera frames.

    The other faces are unpolarized with s0 = 1. ``(6, res, res, 3, 4)`` float64.
    """
    cube = torch.zeros(6, res, res, len(s0), 4, dtype=torch.float64)
    cube[..., 0] = 1.0
    cube[0, :, :, :, 0] = torch.tensor(s0, dtype=torch.float64)
    cube[0, :, :, :, 1] = torch.tensor(s1, dtype=torch.float64)
    return cube
