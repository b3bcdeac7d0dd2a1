"""Camera placements → OpenGL camera-to-world matrices, and the world pose rotation.

All poses are 4×4 OpenGL/Blender camera-to-world matrices (columns right, up, back,
position; the camera looks along −z_cam), the convention of transforms.json. Mitsuba's
``to_world`` of the same camera is ``c2w · diag(−1, 1, −1, 1)`` (:func:`mitsuba_to_world`).
No Mitsuba import here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from data_gen.config import CameraGroup, CameraSettings
from nesp_s2l2.data.poses import look_at

__all__ = [
    "PlacedCamera",
    "euler_xyz_matrix",
    "place_cameras",
    "mitsuba_to_world",
    "OPENGL_TO_MITSUBA",
]

OPENGL_TO_MITSUBA = np.diag([-1.0, 1.0, -1.0, 1.0])


@dataclass
class PlacedCamera:
    """A camera of a split: ``c2w`` (4, 4) OpenGL, its azimuth/elevation before the world pose,
    its samples per pixel (None: the dataset's)."""

    split: str
    c2w: np.ndarray
    azimuth_deg: float
    elevation_deg: float
    spp: int | None = None  # samples per pixel (None: the dataset's render.spp)


def euler_xyz_matrix(angles_deg: list[float] | np.ndarray) -> np.ndarray:
    """R = Rz(c) · Ry(b) · Rx(a) for angles (a, b, c) in degrees (x first, fixed axes)."""
    a, b, c = np.radians(np.asarray(angles_deg, dtype=np.float64))
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx


def mitsuba_to_world(c2w: np.ndarray) -> np.ndarray:
    """Mitsuba sensor ``to_world`` (camera x left, z forward) of an OpenGL c2w."""
    return np.asarray(c2w, dtype=np.float64) @ OPENGL_TO_MITSUBA


def _fibonacci(n: int, z_lo: float, z_hi: float, phase: float) -> np.ndarray:
    """n points spread evenly over the spherical zone z_lo <= z <= z_hi, shape (n, 3)."""
    i = np.arange(n, dtype=np.float64) + 0.5
    z = z_hi - (z_hi - z_lo) * i / n
    golden = math.pi * (3.0 - math.sqrt(5.0))
    phi = phase + golden * i
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return np.stack((r * np.cos(phi), r * np.sin(phi), z), axis=-1)


def _group_directions(group: CameraGroup, rng: np.random.Generator) -> np.ndarray:
    """Unit directions from the target to the cameras (in the world's up-aligned frame)."""
    if group.placement == "orbit":
        if group.azimuths_deg is not None:
            az = np.radians(np.asarray(group.azimuths_deg, dtype=np.float64))
        else:
            az = np.radians(group.azimuth_offset_deg + 360.0 * np.arange(group.count) / group.count)
        el = math.radians(group.elevation_deg)
        return np.stack(
            (math.cos(el) * np.cos(az), math.cos(el) * np.sin(az), np.full_like(az, math.sin(el))),
            axis=-1,
        )
    phase = float(rng.uniform(0.0, 2.0 * math.pi))
    if group.placement == "upper_hemisphere":
        lo = math.sin(math.radians(group.min_elevation_deg))
        hi = math.sin(math.radians(group.max_elevation_deg))
        return _fibonacci(group.count, lo, hi, phase)
    # full sphere, keeping 5° away from the poles so "up" stays well defined
    lim = math.cos(math.radians(5.0))
    return _fibonacci(group.count, -lim, lim, phase)


def _roll(angle_deg: float) -> np.ndarray:
    """Camera-space rotation about z_cam (back axis): right turns towards up."""
    a = math.radians(angle_deg)
    m = np.eye(4)
    m[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return m


def _up_basis(up: np.ndarray) -> np.ndarray:
    """A rotation whose third column is ``up`` (maps local z-up directions to the world)."""
    z = up / np.linalg.norm(up)
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)  # (1, 0, 0) for up = +z
    y = np.cross(z, x)
    return np.stack((x, y, z), axis=-1)


def place_cameras(
    settings: CameraSettings, world_rotation: np.ndarray | None = None, seed: int = 0
) -> list[PlacedCamera]:
    """All cameras of all groups, in group order, with the world pose applied.

    The scene is built about ``settings.target`` with ``settings.up`` as the vertical; the
    world pose ``world_rotation`` (3, 3) then rotates cameras (and, in :mod:`data_gen.scene`,
    every object and emitter) about the world origin.
    """
    rot = np.eye(3) if world_rotation is None else np.asarray(world_rotation, dtype=np.float64)
    pose = np.eye(4)
    pose[:3, :3] = rot
    target = np.asarray(settings.target, dtype=np.float64)
    up = np.asarray(settings.up, dtype=np.float64)
    basis = _up_basis(up)
    rng = np.random.default_rng(seed)
    cameras: list[PlacedCamera] = []
    for group in settings.groups:
        radius = group.radius if group.radius is not None else settings.radius
        aim = target if group.target is None else np.asarray(group.target, dtype=np.float64)
        for d_local in _group_directions(group, rng):
            eye = aim + radius * (basis @ d_local)
            c2w = pose @ look_at(eye, aim, up) @ _roll(group.roll_deg)
            az = math.degrees(math.atan2(d_local[1], d_local[0]))
            el = math.degrees(math.asin(float(np.clip(d_local[2], -1.0, 1.0))))
            cameras.append(PlacedCamera(group.split, c2w, az, el, group.spp))
    return cameras
