"""data.world: a dataset read in a turned world (levelled z-up, or one random rotation).

The oracles are independent of nesp_s2l2.data.world: rays of the turned cameras against the
original rays turned by hand, the mean up vector recomputed in numpy, the 8 box corners
enumerated here, the scene box's world_from_format mapping checked on points."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
import torch

from nesp_s2l2.data import load_dataset, split_rays
from nesp_s2l2.data.config import DataConfig
from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.data.world import apply_world, check_world, rotate_world, world_rotation
from nesp_s2l2.io.config import ConfigError
from nesp_s2l2.io.exr import write_stokes_exr
from nesp_s2l2.rotations import random_rotations
from nesp_s2l2.train.config import ExperimentConfig, config_from_dict, load_config, save_config
from tests.data.data_helpers import look_at

BOX = [[-1.0, -0.5, -0.2], [1.0, 1.5, 0.8]]
WORLD_FROM_FORMAT = [[2.0, 0, 0, 0.5], [0, 2.0, 0, -1.0], [0, 0, 2.0, 0.25], [0, 0, 0, 1.0]]


def _write_capture(root, h: int = 4, w: int = 5) -> None:
    """A small nesp folder whose world is y-down (up ≈ −y, as a COLMAP capture): five cameras
    on a ring in the xz-plane, at various heights, with a distorted OPENCV camera."""
    frames = []
    for i, a in enumerate(np.linspace(0.2, 5.5, 5)):
        eye = np.array([3 * math.cos(a), -0.4 - 0.3 * i, 3 * math.sin(a)])
        c2w = look_at(eye, np.array([0.0, -0.2, 0.0]), np.array([0.05 * i, -1.0, 0.1]))
        split = "test" if i in (1, 3) else "train"
        name = f"{split}_{i:03d}"
        rng = np.random.default_rng(i)
        stokes = rng.normal(size=(h, w, 3, 4)).astype(np.float32)
        stokes[..., 0] = 3.0 + np.abs(stokes[..., 0])
        (root / split).mkdir(exist_ok=True)
        write_stokes_exr(root / split / f"{name}.exr", stokes)
        frames.append(
            {"file_path": f"{split}/{name}.exr", "split": split, "transform_matrix": c2w.tolist()}
        )
    doc = {
        "w": w,
        "h": h,
        "fl_x": 6.0,
        "fl_y": 6.5,
        "cx": 2.4,
        "cy": 2.1,
        "k1": 0.05,
        "p2": 0.01,
        "stokes_frame": "mitsuba_camera",
        "channels": ["R", "G", "B"],
        "scene_bbox": BOX,
        "world_from_format": WORLD_FROM_FORMAT,
        "camera_target": [0.0, -0.2, 0.0],
        "world_up": [0.0, -1.0, 0.0],
        "world_pose": {"rotation": np.eye(3).tolist()},
        "frames": frames,
    }
    (root / "transforms.json").write_text(json.dumps(doc))


@pytest.fixture
def capture(tmp_path):
    root = tmp_path / "capture"
    root.mkdir()
    _write_capture(root)
    return root


def _views(dataset):
    return [v for split in sorted(dataset.splits) for v in dataset.splits[split]]


def _c2ws(dataset) -> np.ndarray:
    return np.stack([v.c2w.double().numpy() for v in _views(dataset)])


def test_turned_dataset_rays_are_the_turned_rays(capture):
    base = load_dataset(capture)
    rot = random_rotations(1, seed=11, include_identity=False)[0]
    turned = rotate_world(base, rot)
    for split in ("train", "test"):
        a = split_rays(base, split, torch.float64)
        b = split_rays(turned, split, torch.float64)
        torch.testing.assert_close(b.origins, a.origins @ rot.T, atol=1e-6, rtol=0)
        torch.testing.assert_close(b.directions, a.directions @ rot.T, atol=1e-6, rtol=0)
        torch.testing.assert_close(b.camera_frames, rot @ a.camera_frames, atol=1e-6, rtol=0)
        assert torch.equal(b.stokes, a.stokes)  # camera-frame Stokes do not change
    for v0, v1 in zip(_views(base), _views(turned), strict=True):
        assert v1.c2w.dtype == v0.c2w.dtype and v1.intrinsics == v0.intrinsics
        assert v1.stokes is v0.stokes
    assert torch.equal(base.splits["train"][0].c2w, load_dataset(capture).splits["train"][0].c2w)


def test_level_puts_the_mean_up_on_plus_z_and_keeps_distances(capture):
    base = prepare_dataset(DataConfig(root=str(capture)))
    up = _c2ws(base)[:, :3, 1].mean(0)
    assert up[1] < -0.9  # the capture's world is y-down
    level = prepare_dataset(DataConfig(root=str(capture), world="level"))
    c2ws = _c2ws(level)
    new_up = c2ws[:, :3, 1].mean(0)
    np.testing.assert_allclose(new_up / np.linalg.norm(new_up), [0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(
        np.linalg.norm(c2ws[:, :3, 3], axis=1),
        np.linalg.norm(_c2ws(base)[:, :3, 3], axis=1),
        rtol=1e-6,
    )
    rot = np.asarray(level.meta["world_rotation"])
    np.testing.assert_allclose(rot @ (up / np.linalg.norm(up)), [0, 0, 1], atol=1e-12)
    assert level.meta["world_setting"] == "level"


def test_random_world_is_a_fixed_proper_rotation(capture):
    base = load_dataset(capture)
    r3 = world_rotation(base, "random:3")
    assert r3.dtype == torch.float64 and tuple(r3.shape) == (3, 3)
    torch.testing.assert_close(r3.T @ r3, torch.eye(3, dtype=torch.float64), atol=1e-12, rtol=0)
    assert abs(float(torch.linalg.det(r3)) - 1.0) < 1e-12
    assert torch.equal(r3, world_rotation(base, "random:3"))
    assert float((r3 - world_rotation(base, "random:4")).abs().max()) > 0.1
    assert float((r3 - torch.eye(3, dtype=torch.float64)).abs().max()) > 0.1
    one = prepare_dataset(DataConfig(root=str(capture), world="random:3"))
    two = prepare_dataset(DataConfig(root=str(capture), world="random:3"))
    for a, b, c in zip(_views(one), _views(two), _views(base), strict=True):
        assert torch.equal(a.c2w, b.c2w)
        np.testing.assert_allclose(
            a.c2w[:3, :3].double().numpy(), r3.numpy() @ c.c2w[:3, :3].double().numpy(), atol=1e-6
        )
    np.testing.assert_allclose(one.meta["world_rotation"], r3.numpy(), atol=0)


def test_scene_box_is_the_box_of_the_turned_corners(capture):
    base = load_dataset(capture)
    rot = random_rotations(1, seed=5, include_identity=False)[0]
    turned = rotate_world(base, rot)
    box = turned.scene_bbox.double().numpy()
    corners = np.array(list(itertools.product(*np.asarray(BOX).T))) @ rot.numpy().T  # (8, 3)
    assert np.all(corners >= box[0] - 1e-6) and np.all(corners <= box[1] + 1e-6)
    np.testing.assert_allclose(box, [corners.min(0), corners.max(0)], atol=1e-6)  # tight
    np.testing.assert_allclose(turned.meta["scene_bbox"], box, atol=1e-6)


def test_a_box_that_stands_for_a_ball_is_the_box_of_the_turned_ball(capture):
    """IDR's unit sphere (the angles reader's box [-1, 1]^3 and meta scene_ball): turned
    about the origin it is the same ball, so the box stays the same cube (not the sqrt(3)
    larger box of its turned corners); a ball off the origin moves with the rotation."""
    import dataclasses

    base = load_dataset(capture)
    rot = random_rotations(1, seed=5, include_identity=False)[0]
    for centre, radius in (([0.0, 0.0, 0.0], 1.0), ([0.5, -0.2, 0.1], 0.7)):
        meta = {**base.meta, "scene_ball": {"centre": centre, "radius": radius}}
        c = np.asarray(centre)
        ball = dataclasses.replace(
            base, meta=meta, scene_bbox=torch.tensor(np.stack((c - radius, c + radius)))
        )
        turned = rotate_world(ball, rot)
        moved = rot.numpy() @ c
        want = np.stack((moved - radius, moved + radius))
        np.testing.assert_allclose(turned.scene_bbox.double().numpy(), want, atol=1e-12)
        np.testing.assert_allclose(turned.meta["scene_ball"]["centre"], moved, atol=1e-12)
        corners_box = rotate_world(base, rot).scene_bbox  # no ball: the turned corners
        assert not torch.allclose(corners_box.double(), turned.scene_bbox.double())


def test_world_space_meta_follows_the_rotation(capture):
    base = load_dataset(capture)
    rot = random_rotations(1, seed=8, include_identity=False)[0].numpy()
    turned = apply_world(base, "random:8")
    np.testing.assert_allclose(turned.meta["world_rotation"], rot, atol=0)
    # world_from_format still maps a point of this world to the same point of the files' world
    point = np.array([0.3, -0.7, 1.1, 1.0])
    moved = np.append(rot @ point[:3], 1.0)
    np.testing.assert_allclose(
        np.asarray(turned.meta["world_from_format"]) @ moved,
        np.asarray(WORLD_FROM_FORMAT) @ point,
        atol=1e-12,
    )
    np.testing.assert_allclose(turned.meta["camera_target"], rot @ [0.0, -0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(turned.meta["world_up"], rot @ [0.0, -1.0, 0.0], atol=1e-12)
    assert turned.meta["world_pose"] == base.meta["world_pose"]  # provenance, left as is
    assert base.meta["world_from_format"] == WORLD_FROM_FORMAT and "world_rotation" not in base.meta
    twice = apply_world(turned, "level")
    np.testing.assert_allclose(
        twice.meta["world_rotation"],
        np.asarray(world_rotation(turned, "level")) @ rot,
        atol=1e-12,
    )


def test_as_read_changes_nothing(capture):
    base = load_dataset(capture)
    assert apply_world(base, "as_read") is base
    assert DataConfig().world == "as_read"
    got = prepare_dataset(DataConfig(root=str(capture), world="as_read"))
    for a, b in zip(_views(got), _views(base), strict=True):
        assert torch.equal(a.c2w, b.c2w) and a.c2w.dtype == b.c2w.dtype
        assert torch.equal(a.stokes, b.stokes)
    assert torch.equal(got.scene_bbox, base.scene_bbox)
    assert "world_rotation" not in got.meta and "world_setting" not in got.meta


@pytest.mark.parametrize("bad", ["random:x", "random:", "random:-1", "levelled", "Random:3", ""])
def test_a_bad_world_is_one_line_naming_it(bad):
    with pytest.raises(ConfigError) as info:
        config_from_dict({"data": {"world": bad}}, "x.yaml")
    message = str(info.value)
    assert "\n" not in message and "data.world" in message and repr(bad) in message
    with pytest.raises(ValueError, match=repr(bad)):
        check_world(bad)


def test_a_saved_run_config_reads_the_same_world(capture, tmp_path):
    config = ExperimentConfig(data=DataConfig(root=str(capture), world="random:3"))
    save_config(config, tmp_path / "config.yaml")
    again = load_config(tmp_path / "config.yaml")
    assert again.data.world == "random:3"
    first, second = prepare_dataset(config.data), prepare_dataset(again.data)
    for a, b in zip(_views(first), _views(second), strict=True):
        assert torch.equal(a.c2w, b.c2w)
