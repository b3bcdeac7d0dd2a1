"""An analytic polarimetric scene for tests and quick checks (no renderer, no files).

A diffuse, partially polarizing sphere (radius ``radius`` at the origin) under a Rayleigh sky
(:func:`nesp_s2l2.sky.rayleigh_sky`), seen from cameras on a ring around it, at the sphere's
height and slightly above/below — so test rays cross the world xy-plane (the Duff seam) in
front of a polarized background. Every value is computed frame-free (the E-field direction is
built from vectors), so the ground truth is continuous across every frame-field seam.

- Sky (rays that miss the sphere): Rayleigh sky with the sun at ``sun_dir``, times a per-
  channel tint.
- Sphere: s0 = albedo_c · (0.25 + 0.75 max(n·l, 0)); linearly polarized with DoP
  0.4 · (1 − (n·z)²) (grazing views polarize most), E-field along the normal's projection
  onto the image plane.
"""

from __future__ import annotations

import math

import torch

from nesp_s2l2.data.poses import look_at
from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.types import PolarDataset, View
from nesp_s2l2.sky import rayleigh_sky

__all__ = ["analytic_scene", "analytic_stokes"]

_ALBEDO = torch.tensor([0.8, 0.5, 0.3])
_SKY_TINT = torch.tensor([0.35, 0.45, 0.6])


def analytic_stokes(
    origins: torch.Tensor,
    directions: torch.Tensor,
    frames: torch.Tensor,
    radius: float = 0.5,
    sun_dir=(0.3, 0.5, 0.6),
) -> torch.Tensor:
    """Ground truth ``(N, 3, 4)``: camera-frame Stokes of rays ``(N, 3)``, frames ``(N, 3, 3)``."""
    o = origins.double()
    d = directions.double()
    f = frames.double()
    b = (o * d).sum(-1)
    c = (o * o).sum(-1) - radius * radius
    disc = b * b - c
    hit = disc > 0
    t = -b - torch.sqrt(disc.clamp_min(0))
    hit = hit & (t > 0)
    sun = torch.nn.functional.normalize(torch.tensor(sun_dir, dtype=torch.float64), dim=0)
    sky = rayleigh_sky(d, f, sun, dop_max=0.8, validate=False)  # (N, 4)
    out = sky[:, None, :] * _SKY_TINT.double()[None, :, None]  # (N, 3, 4)
    p = o + t[:, None] * d
    n = p / radius
    z = -d
    shade = 0.25 + 0.75 * (n * sun).sum(-1).clamp_min(0)
    s0 = _ALBEDO.double()[None, :] * shade[:, None]  # (N, 3)
    ndotz = (n * z).sum(-1)
    e = n - ndotz[:, None] * z  # |e|² = 1 − (n·z)²
    ex = (e * f[..., :, 0]).sum(-1)
    ey = (e * f[..., :, 1]).sum(-1)
    pol = 0.4 * s0  # DoP 0.4 |e|²: s1 + i s2 = 0.4 s0 (ex + i ey)²
    sphere = torch.stack(
        (
            s0,
            pol * (ex * ex - ey * ey)[:, None],
            pol * (2 * ex * ey)[:, None],
            torch.zeros_like(s0),
        ),
        dim=-1,
    )
    return torch.where(hit[:, None, None], sphere, out).float()


def analytic_scene(
    size: int = 32,
    radius: float = 0.5,
    ring: float = 2.5,
    fov_deg: float = 40.0,
    train_azimuths: int = 16,
    test_azimuths: tuple[float, ...] = (22.0, 113.0, 202.0),
) -> PolarDataset:
    """The analytic scene as a :class:`PolarDataset` (train: ring at elevations 0°, ±15°;
    test: elevation 0° at azimuths away from multiples of 90°)."""
    fov = math.radians(fov_deg)

    def make(name: str, az_deg: float, el_deg: float) -> View:
        az, el = math.radians(az_deg), math.radians(el_deg)
        pos = ring * torch.tensor(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )
        view = View(name, look_at(pos, torch.zeros(3)).float(), size, size, fov)
        rays = view_rays(view)
        stokes = analytic_stokes(rays.origins, rays.directions, rays.camera_frames, radius)
        view.stokes = stokes.reshape(size, size, 3, 4)
        return view

    train = []
    for el, count in (
        (0.0, train_azimuths),
        (15.0, train_azimuths // 2),
        (-12.0, train_azimuths // 2),
    ):
        for i in range(count):
            az = 360.0 * i / count + (7.0 if el else 0.0)
            train.append(make(f"train_{len(train):03d}", az, el))
    test = [make(f"test_{i:03d}", az, 0.0) for i, az in enumerate(test_azimuths)]
    box = torch.tensor([[-radius, -radius, -radius], [radius, radius, radius]]) * 1.2
    return PolarDataset(
        "analytic", ["R", "G", "B"], {"train": train, "test": test}, box, {"analytic": True}
    )
