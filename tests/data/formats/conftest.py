"""A camera (rolled or not, in a z-up or y-up world) in front of an ideal linear polarizer
with a known axis: the known answer the format tests write in each project's own way.

Geometry only (numpy, no nesp_s2l2 frames): the camera looks along ``forward``; rolling it by
ψ turns its right vector towards its up vector. A polarizer whose transmission axis is the
world vector ``axis`` fills the view; the light reaching pixel (row, col) is fully linearly
polarized with its E-field along ``axis`` minus its component along the ray. The sensor's
polarizer angle θ is measured on the sensor from image right towards image up (the layout
nesp_s2l2.data.dofp establishes on a real IMX250MZR photo), so a pixel behind a polarizer at
θ records ½ (1 + cos 2(α − θ)) with α = atan2(E · up, E · right).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from tests.core.core_helpers import random_rotations


def camera_scene(
    roll_deg: float = 0.0,
    world_up: str = "z",
    axis: tuple[float, float, float] | None = None,
    size: int = 16,
    fov_deg: float = 6.0,
    rotation: np.ndarray | None = None,
) -> SimpleNamespace:
    """The camera and what it sees; ``rotation`` turns the whole world (camera and the default
    polarizer axis, world x) by a ``(3, 3)`` rotation: a world neither z- nor y-up."""
    if world_up == "z":
        forward, up0 = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    elif world_up == "y":
        forward, up0 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    else:
        raise ValueError(world_up)
    if rotation is not None:
        forward, up0 = rotation @ forward, rotation @ up0
    right0 = np.cross(forward, up0)
    psi = math.radians(roll_deg)
    right = math.cos(psi) * right0 + math.sin(psi) * up0
    up = -math.sin(psi) * right0 + math.cos(psi) * up0
    centre = -2.0 * forward + np.array([0.1, -0.2, 0.3])
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, up, -forward, centre
    fx = 0.5 * size / math.tan(math.radians(fov_deg) / 2)
    cx = cy = 0.5 * size
    cols, rows = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)
    x, y = (cols - cx) / fx, (rows - cy) / fx  # right, down
    d = x[..., None] * right - y[..., None] * up + forward
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    a = right0 if axis is None else np.asarray(axis, dtype=np.float64)
    e = a - (d @ a)[..., None] * d
    e /= np.linalg.norm(e, axis=-1, keepdims=True)
    alpha = np.arctan2(e @ up, e @ right)  # from image right towards image up
    return SimpleNamespace(
        c2w=c2w,
        fx=fx,
        cx=cx,
        cy=cy,
        size=size,
        d=d,
        e=e,
        alpha=alpha,
        right=right,
        up=up,
        forward=forward,
        axis=a,
    )


def intensities(alpha: np.ndarray, theta_deg: float) -> np.ndarray:
    """Malus: what a sensor polarizer at θ records of fully polarized unit light at α."""
    return 0.5 * (1.0 + np.cos(2.0 * (alpha - math.radians(theta_deg))))


def world_mat(scene: SimpleNamespace, scale: float = 1.0) -> np.ndarray:
    """IDR ``world_mat`` = K [R | t] (OpenCV world-to-camera: x right, y down, z forward) of
    the scene's camera, its K in pixels of an image ``scale`` times the scene's size."""
    K = np.eye(4)
    K[0, 0] = K[1, 1] = scene.fx * scale
    K[0, 2], K[1, 2] = scene.cx * scale, scene.cy * scale
    c2w_cv = np.eye(4)
    c2w_cv[:3, 0], c2w_cv[:3, 1], c2w_cv[:3, 2] = scene.right, -scene.up, scene.forward
    c2w_cv[:3, 3] = scene.c2w[:3, 3]
    return K @ np.linalg.inv(c2w_cv)


def world_rotation(seed: int) -> np.ndarray:
    """A random ``(3, 3)`` rotation of the world (tests/core/core_helpers.random_rotations)."""
    return random_rotations(np.random.default_rng(seed), 1)[0]


def aolp_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a − b| modulo π (AoLP is an axis), radians."""
    return np.abs((a - b + np.pi / 2) % np.pi - np.pi / 2)


@pytest.fixture
def scene_tools() -> SimpleNamespace:
    return SimpleNamespace(
        camera_scene=camera_scene,
        intensities=intensities,
        world_mat=world_mat,
        aolp_difference=aolp_difference,
        world_rotation=world_rotation,
    )
