"""Camera geometry of the capture path: COLMAP's world-to-camera ↔ our OpenGL camera-to-world,
levelling a recovered world (``--up``), and the similarity alignment behind the pose errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from nesp_s2l2.capture.sfm import c2w_from_cam_from_world, cam_from_world_from_c2w
from nesp_s2l2.capture.world import (
    CAMERA_DISTANCE,
    Similarity,
    mean_up,
    rotation_between,
    scene_box,
    transform_c2w,
    umeyama,
    world_transform,
)
from nesp_s2l2.data.poses import look_at
from nesp_s2l2.data.rays import pixel_directions
from nesp_s2l2.data.types import Intrinsics
from nesp_s2l2.eval.pose_errors import pose_errors
from nesp_s2l2.rotations import random_rotations


def _orbit(count: int = 12, radius: float = 4.0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    c2ws = []
    for i in range(count):
        az, el = 2 * math.pi * i / count, math.radians(10 + 30 * rng.random())
        eye = radius * np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )
        c2ws.append(look_at(eye, np.array([0.0, 0.0, 0.3])))
    return np.stack(c2ws)


def _random_similarity(seed: int) -> Similarity:
    rng = np.random.default_rng(seed)
    rotation = random_rotations(1, seed=seed, include_identity=False)[0].numpy()
    return Similarity(float(rng.uniform(0.2, 5.0)), rotation, rng.normal(0, 3, 3))


# ---------------------------------------------------------------------- COLMAP ↔ OpenGL poses
def test_cam_from_world_of_a_known_camera():
    """A camera at (0, −4, 0) looking at the origin with world +z up: COLMAP's camera axes are
    x right, y DOWN, z forward, so the origin lies at (0, 0, 4), world +z points along camera
    −y, world +x (the camera's right) along +x."""
    c2w = look_at(np.array([0.0, -4.0, 0.0]), np.zeros(3))
    m = cam_from_world_from_c2w(c2w)
    rot, t = m[:, :3], m[:, 3]
    np.testing.assert_allclose(rot @ np.zeros(3) + t, [0, 0, 4], atol=1e-12)
    np.testing.assert_allclose(rot @ [0, 0, 1], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(rot @ [1, 0, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(c2w_from_cam_from_world(m), c2w, atol=1e-12)


def test_colmap_projection_lands_on_our_pixel_ray():
    """A world point projected by COLMAP's pinhole (u = fx·x/z + cx with x, y, z the
    cam_from_world point) lies on the ray our loader casts through pixel (u, v)."""
    c2w = _orbit(3)[1]
    intr = Intrinsics(40.0, 42.0, 16.5, 15.0)
    m = cam_from_world_from_c2w(c2w)
    dirs = pixel_directions(torch.from_numpy(c2w), 32, 30, 1.0, intr).numpy()  # (H, W, 3)
    for row, col in ((0, 0), (7, 20), (29, 31)):
        d = dirs[row, col]
        point = c2w[:3, 3] + 3.7 * d
        x, y, z = m[:, :3] @ point + m[:, 3]
        assert z > 0
        u, v = intr.fl_x * x / z + intr.cx, intr.fl_y * y / z + intr.cy
        np.testing.assert_allclose([u, v], [col + 0.5, row + 0.5], atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_similarity_moves_cameras_like_their_points(seed):
    """Moving the world by a similarity moves cam_from_world consistently: a point's camera
    coordinates scale by s and nothing else changes."""
    c2ws, sim = _orbit(5, seed=seed), _random_similarity(seed)
    moved = transform_c2w(c2ws, sim)
    point = np.array([0.3, -0.2, 0.5])
    for before, after in zip(c2ws, moved, strict=True):
        m0, m1 = cam_from_world_from_c2w(before), cam_from_world_from_c2w(after)
        p0 = m0[:, :3] @ point + m0[:, 3]
        p1 = m1[:, :3] @ sim.apply(point) + m1[:, 3]
        np.testing.assert_allclose(p1, sim.scale * p0, atol=1e-9)


# ---------------------------------------------------------------------- --up levelling
@pytest.mark.parametrize("seed", range(5))
def test_up_auto_levels_a_randomly_rotated_capture(seed):
    """Cameras of a level orbit, moved by a random similarity (COLMAP's arbitrary world):
    ``--up auto`` brings their mean up vector back to +z, the whole map truth → levelled is a
    similarity taking the truth's mean up to +z, the scene box centre goes to the origin and
    the cameras' median distance from it to CAMERA_DISTANCE."""
    truth = _orbit(12, seed=seed)
    points = np.random.default_rng(seed).uniform(-1, 1, (200, 3)) * [1.5, 1.5, 0.4] + [0, 0, 0.4]
    sim = _random_similarity(seed)
    recovered, rec_points = transform_c2w(truth, sim), sim.apply(points)
    level = world_transform(recovered, rec_points, "auto")
    levelled = transform_c2w(recovered, level)
    np.testing.assert_allclose(mean_up(levelled), [0, 0, 1], atol=1e-9)
    total = sim.then(level)
    np.testing.assert_allclose(total.rotation @ mean_up(truth), [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(transform_c2w(truth, total), levelled, atol=1e-9)
    box = scene_box(level.apply(rec_points))
    np.testing.assert_allclose(box.mean(0), 0, atol=1e-9)
    dist = np.linalg.norm(levelled[:, :3, 3], axis=1)
    assert np.median(dist) == pytest.approx(CAMERA_DISTANCE, rel=1e-9)


def test_up_auto_rotation_is_about_the_vertical_only():
    """With the truth exactly level (mean up = +z), auto-levelling the rotated copy gives back
    a rotation whose third row is (0, 0, 1): only a turn about z remains."""
    truth = _orbit(8)
    truth_up = mean_up(truth)
    fix = rotation_between(truth_up, np.array([0, 0, 1.0]))
    truth = transform_c2w(truth, Similarity(1.0, fix, np.zeros(3)))
    points = np.random.default_rng(1).normal(0, 0.5, (100, 3))
    sim = _random_similarity(7)
    level = world_transform(transform_c2w(truth, sim), sim.apply(points), "auto")
    np.testing.assert_allclose(sim.then(level).rotation[2], [0, 0, 1], atol=1e-9)


def test_up_axis_and_none():
    c2ws = _orbit(6)
    points = np.random.default_rng(2).normal(0, 0.5, (50, 3))
    np.testing.assert_array_equal(world_transform(c2ws, points, "none").matrix(), np.eye(4))
    sim = world_transform(c2ws, points, "-y")
    np.testing.assert_allclose(sim.rotation @ [0, -1, 0], [0, 0, 1], atol=1e-12)
    with pytest.raises(ValueError, match="--up: unknown choice 'up'"):
        world_transform(c2ws, points, "up")


# ---------------------------------------------------------------------- alignment and errors
@pytest.mark.parametrize("seed", range(5))
def test_umeyama_recovers_a_similarity(seed):
    sim = _random_similarity(seed)
    src = np.random.default_rng(seed).normal(0, 1, (20, 3))
    fit = umeyama(src, sim.apply(src))
    assert fit.scale == pytest.approx(sim.scale, rel=1e-10)
    np.testing.assert_allclose(fit.rotation, sim.rotation, atol=1e-10)
    np.testing.assert_allclose(fit.translation, sim.translation, atol=1e-9)


def test_umeyama_never_returns_a_reflection():
    """Points mirrored in a plane: the best proper rotation, det +1 (Umeyama's correction)."""
    src = np.random.default_rng(3).normal(0, 1, (30, 3))
    fit = umeyama(src, src * [1, 1, -1])
    assert np.linalg.det(fit.rotation) == pytest.approx(1.0)


def test_pose_errors_after_alignment():
    """Recovered = truth in another world (exact) → zero errors; one camera turned by 2° and
    one moved by 5 % of the rig's extent → those errors, the others (nearly) unaffected."""
    truth = _orbit(10)
    recovered = transform_c2w(truth, _random_similarity(4))
    exact = pose_errors(recovered, truth)
    assert exact["rotation_deg_max"] < 1e-8 and exact["centre_pct_max"] < 1e-8
    bad = recovered.copy()
    turn = rotation_between([1, 0, 0], [math.cos(math.radians(2)), math.sin(math.radians(2)), 0])
    bad[3, :3, :3] = turn @ bad[3, :3, :3]
    errors = pose_errors(bad, truth)
    assert errors["rotation_deg"][3] == pytest.approx(2.0, abs=1e-6)
    assert np.delete(errors["rotation_deg"], 3).max() < 1e-6
    moved = truth.copy()
    moved[5, :3, 3] += 0.05 * errors["scene_size"] * np.array([0, 0, 1.0])
    centre = pose_errors(moved, truth)["centre_pct"]
    assert 2.0 < centre[5] < 5.0  # one camera off by 5 %, spread a little by the alignment
    assert np.delete(centre, 5).max() < centre[5] / 2
