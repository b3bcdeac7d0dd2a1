"""Camera placements and overrides (no Mitsuba)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from data_gen.cameras import euler_xyz_matrix, mitsuba_to_world, place_cameras
from data_gen.config import parse_config
from data_gen.flags import apply_flags
from nesp_s2l2.data.poses import look_at


def test_look_at_is_opengl():
    eye, target = np.array([3.0, 1.0, 2.0]), np.array([0.0, 0.0, 1.0])
    c2w = look_at(eye, target, [0, 0, 1])
    rot = c2w[:3, :3]
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    forward = -rot[:, 2]
    np.testing.assert_allclose(forward, (target - eye) / np.linalg.norm(target - eye))
    assert rot[2, 1] > 0 and abs(rot[2, 0]) < 1e-12  # up has +z, right is horizontal
    # Mitsuba's to_world: x left, z forward, same up and position
    m = mitsuba_to_world(c2w)
    np.testing.assert_allclose(m[:3, 2], forward)
    np.testing.assert_allclose(m[:3, 0], -rot[:, 0])
    np.testing.assert_allclose(m[:3, 3], eye)
    # straight down still gives a valid frame
    down = look_at([0, 0, 5], [0, 0, 0], [0, 0, 1])[:3, :3]
    np.testing.assert_allclose(down.T @ down, np.eye(3), atol=1e-12)


def _groups(make_config, *groups):
    return parse_config(
        make_config(cameras={"target": [0, 0, 1], "radius": 3.0, "groups": list(groups)}), "x.yaml"
    )


def test_placements(make_config):
    cfg = _groups(
        make_config,
        {
            "split": "train",
            "placement": "orbit",
            "count": 4,
            "elevation_deg": 10,
            "azimuth_offset_deg": 45,
        },
        {
            "split": "val",
            "placement": "upper_hemisphere",
            "count": 30,
            "min_elevation_deg": 20,
            "max_elevation_deg": 60,
        },
        {"split": "test", "placement": "full_sphere", "count": 50},
        {"split": "test", "placement": "orbit", "azimuths_deg": [30, 200], "radius": 2.0},
    )
    cams = place_cameras(cfg.cameras)
    assert [c.split for c in cams].count("val") == 30 and len(cams) == 4 + 30 + 50 + 2
    target = np.array([0.0, 0.0, 1.0])
    for cam in cams:
        c2w = cam.c2w
        offset = c2w[:3, 3] - target
        np.testing.assert_allclose(-c2w[:3, 2], -offset / np.linalg.norm(offset), atol=1e-12)
    ring = cams[:4]
    assert [round(c.azimuth_deg) for c in ring] == [45, 135, -135, -45]
    assert all(c.elevation_deg == pytest.approx(10) for c in ring)
    hemi = [c for c in cams if c.split == "val"]
    assert all(20 - 1e-9 <= c.elevation_deg <= 60 + 1e-9 for c in hemi)
    sphere = cams[34:84]
    assert min(c.elevation_deg for c in sphere) < -60 and max(c.elevation_deg for c in sphere) > 60
    assert np.linalg.norm(cams[-1].c2w[:3, 3] - target) == pytest.approx(2.0)
    assert cams[-1].azimuth_deg == pytest.approx(-160.0)


def test_group_target_moves_the_look_at_point_not_the_others(make_config):
    """A group's own ``target``: its cameras sit ``radius`` from it and look at it; the other
    groups keep the settings' target, and a config without group targets fingerprints as
    before (no ``target`` key in its groups)."""
    aim = [0.5, -0.2, 2.0]
    cfg = _groups(
        make_config,
        {"split": "train", "placement": "orbit", "count": 2, "elevation_deg": 30},
        {
            "split": "test",
            "placement": "orbit",
            "count": 3,
            "elevation_deg": 20,
            "radius": 2.5,
            "target": aim,
        },
    )
    cams = place_cameras(cfg.cameras)
    for cam, centre in zip(cams, [[0.0, 0.0, 1.0]] * 2 + [aim] * 3, strict=True):
        offset = cam.c2w[:3, 3] - np.asarray(centre)
        np.testing.assert_allclose(-cam.c2w[:3, 2], -offset / np.linalg.norm(offset), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(cams[2].c2w[:3, 3] - aim), 2.5, atol=1e-12)
    assert cams[4].elevation_deg == pytest.approx(20)
    groups = cfg.to_dict()["cameras"]["groups"]
    assert "target" not in groups[0] and groups[1]["target"] == aim
    with pytest.raises(ValueError, match="target"):
        _groups(make_config, {"split": "train", "placement": "orbit", "target": [0, 1]})


def test_world_pose_rotates_cameras(make_config):
    cfg = _groups(make_config, {"split": "train", "placement": "orbit", "count": 3})
    rot = euler_xyz_matrix([30, -40, 75])
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    plain, posed = place_cameras(cfg.cameras), place_cameras(cfg.cameras, rot)
    for a, b in zip(plain, posed, strict=True):
        np.testing.assert_allclose(b.c2w[:3, :], rot @ a.c2w[:3, :], atol=1e-12)
    # R = Rz Ry Rx: x first
    np.testing.assert_allclose(euler_xyz_matrix([90, 0, 0]) @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(euler_xyz_matrix([90, 0, 90]) @ [0, 1, 0], [0, 0, 1], atol=1e-12)


def test_view_override_keeps_proportions(make_config):
    cfg = _groups(
        make_config,
        {"split": "train", "placement": "orbit", "count": 24},
        {"split": "train", "placement": "orbit", "count": 8, "elevation_deg": 15},
        {"split": "train", "placement": "orbit", "count": 8, "elevation_deg": -8},
        {"split": "test", "placement": "orbit", "azimuths_deg": [30, 60]},
    )
    small = apply_flags(cfg, views=10, res=32, spp=3, seed=5)
    counts = [g.count for g in small.cameras.groups]
    assert counts == [6, 2, 2, 2] and sum(counts[:3]) == 10
    assert (small.render.width, small.render.height, small.render.spp) == (32, 24, 3)
    assert small.render.seed == 5 and cfg.render.width == 8  # the original is untouched
    assert [g.count for g in apply_flags(cfg, views=2).cameras.groups] == [1, 1, 2]
    twins = _groups(make_config, *[{"split": "train", "placement": "orbit", "count": 4}] * 3)
    assert [g.count for g in apply_flags(twins, views=2).cameras.groups] == [1, 1]
    with pytest.raises(ValueError, match="--views"):
        apply_flags(cfg, views=0)
    assert math.isclose(apply_flags(cfg, views=41).cameras.groups[0].count, 25)


def test_roll_turns_right_towards_up(make_config):
    plain = _groups(make_config, {"split": "train", "placement": "orbit", "count": 1})
    rolled = _groups(
        make_config, {"split": "train", "placement": "orbit", "count": 1, "roll_deg": 90.0}
    )
    a, b = place_cameras(plain.cameras)[0].c2w, place_cameras(rolled.cameras)[0].c2w
    np.testing.assert_allclose(b[:3, 0], a[:3, 1], atol=1e-12)  # right -> old up
    np.testing.assert_allclose(b[:3, 2:], a[:3, 2:], atol=1e-12)  # same axis and position
