"""A textured scene ray-cast in numpy, photographed by an ideal IMX250MZR: raw mosaics with
known cameras, for the capture tests that need no Mitsuba (and run in seconds).

The scene: a floor (z = 0, |x|, |y| ≤ 2.5) and three spheres, all covered with 3-octave value
noise of the 3-D hit point (distinctive detail, no repetition, as SfM needs), lit evenly, the
background black. The light is unpolarized except for a DoLP that varies with the texture, so
the raw cells differ.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from nesp_s2l2.data.dofp import CELL_ANGLES_DEG
from nesp_s2l2.data.poses import look_at
from nesp_s2l2.data.rays import pixel_directions
from nesp_s2l2.io.raw import write_raw_png

SPHERES = (
    (np.array([0.0, 0.0, 0.8]), 0.8),
    (np.array([1.3, -0.9, 0.5]), 0.5),
    (np.array([-1.2, 1.1, 0.6]), 0.6),
)
FLOOR = 2.5


def _value_noise(points: np.ndarray, seed: int = 0) -> np.ndarray:
    """(N, 3) points → (N,) in [0, 1]: trilinear value noise, octaves at 6, 14, 30 cells/unit."""
    rng = np.random.default_rng(seed)
    total = np.zeros(len(points))
    for weight, freq in ((0.4, 8.0), (0.35, 20.0), (0.25, 45.0)):
        lattice = rng.random((64, 64, 64))
        q = points * freq
        i0 = np.floor(q).astype(np.int64)
        f = q - i0
        f = f * f * (3 - 2 * f)
        acc = np.zeros(len(points))
        for corner in range(8):
            o = np.array([(corner >> k) & 1 for k in range(3)])
            idx = (i0 + o) % 64
            w = np.prod(np.where(o, f, 1 - f), axis=1)
            acc += w * lattice[idx[:, 0], idx[:, 1], idx[:, 2]]
        total += weight * acc
    return total


def _hit_points(origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) nearest hit points of rays from ``origin`` and whether they hit anything."""
    t = np.full(len(dirs), np.inf)
    for centre, radius in SPHERES:
        oc = origin - centre
        b = dirs @ oc
        disc = b * b - (oc @ oc - radius * radius)
        root = -b - np.sqrt(np.maximum(disc, 0))
        t = np.where((disc > 0) & (root > 1e-6) & (root < t), root, t)
    with np.errstate(divide="ignore", invalid="ignore"):
        tf = -origin[2] / dirs[:, 2]
    hit_floor = (tf > 1e-6) & (tf < t)
    p = origin + tf[:, None] * dirs
    hit_floor &= (np.abs(p[:, 0]) <= FLOOR) & (np.abs(p[:, 1]) <= FLOOR)
    t = np.where(hit_floor, tf, t)
    hit = np.isfinite(t)
    return origin + np.where(hit, t, 0)[:, None] * dirs, hit


def orbit_cameras(count: int, radius: float = 4.5, seed: int = 0) -> list[np.ndarray]:
    """OpenGL c2w of ``count`` cameras on an orbit around the scene, elevations 20–40°."""
    rng = np.random.default_rng(seed)
    c2ws = []
    for i in range(count):
        az = 2 * math.pi * i / count
        el = math.radians(20 + 20 * rng.random())
        eye = radius * np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )
        c2ws.append(look_at(eye, np.array([0.0, 0.0, 0.5])))
    return c2ws


def render_raw_folder(
    folder: Path, count: int = 12, size: int = 128, fov_deg: float = 50.0, seed: int = 0
) -> tuple[list[np.ndarray], float]:
    """Write ``count`` 12-bit raw mosaics (``view_000.png`` …, 16-bit MSB-aligned) of the scene
    into ``folder``; returns their true OpenGL c2w and the focal length in pixels."""
    folder.mkdir(parents=True, exist_ok=True)
    fov = math.radians(fov_deg)
    focal = 0.5 * size / math.tan(0.5 * fov)
    theta = np.deg2rad(np.tile(CELL_ANGLES_DEG, (size // 2, size // 2)))
    c2ws = orbit_cameras(count, seed=seed)
    rng = np.random.default_rng(seed + 1)
    for i, c2w in enumerate(c2ws):
        d = pixel_directions(torch.from_numpy(c2w), size, size, fov).reshape(-1, 3).numpy()
        points, hit = _hit_points(c2w[:3, 3], d)
        s0 = np.where(hit, 0.05 + 1.5 * _value_noise(points) ** 2, 0.0).reshape(size, size)
        dolp = np.where(hit, 0.3 * _value_noise(points + 7.0, seed=1), 0.0).reshape(size, size)
        s1, s2 = s0 * dolp * 0.8, s0 * dolp * 0.6
        intensity = 0.5 * (s0 + s1 * np.cos(2 * theta) + s2 * np.sin(2 * theta))
        values = intensity * 4095 + rng.normal(0, 2.0, intensity.shape)
        write_raw_png(folder / f"view_{i:03d}.png", np.clip(np.round(values), 0, 4095), bits=12)
    return c2ws, focal
