"""Direction-only experiment: its geometry is a true world rotation, and the physics result
(S2L2 insensitive to the pose and to the Duff plane, the frame heads not)."""

from __future__ import annotations

import math

import pytest
import torch

from nesp_s2l2.experiments.direction_only import (
    DirectionOnlyConfig,
    _observation,
    band_directions,
    fit_direction_only,
)
from nesp_s2l2.experiments.world_rotation import mean_std, pose_dataset_overrides
from nesp_s2l2.rotations import random_rotations, spherical_fibonacci


def test_rotations_are_proper_and_start_with_identity():
    r = random_rotations(20, seed=3)
    eye = torch.eye(3, dtype=torch.float64)
    assert torch.allclose(r[0], eye)
    assert torch.allclose(r @ r.transpose(-1, -2), eye.expand(20, 3, 3), atol=1e-12)
    assert torch.allclose(torch.linalg.det(r), torch.ones(20, dtype=torch.float64))


def test_band_sets_lie_in_their_bands():
    z = band_directions("duff_plane", 500, 2.0)
    assert torch.allclose(z.norm(dim=-1), torch.ones(500, dtype=torch.float64))
    assert float(z[:, 2].abs().max()) <= math.sin(math.radians(2.0))
    p = band_directions("poles", 500, 2.0)
    assert float(p[:, 2].abs().min()) >= math.cos(math.radians(2.0))
    assert (p[:, 2] > 0).sum() == 250
    f = spherical_fibonacci(1000)
    assert abs(float(f.mean(0).norm())) < 1e-3  # evenly spread


def test_rotated_experiment_has_the_rotated_ground_truth():
    # Stokes in the observation frames are scalars under a common rotation of directions,
    # frames' up vectors and sun: pose R sees exactly the same numbers as pose 0.
    r = random_rotations(3, seed=5)[1:]
    z0 = spherical_fibonacci(64)
    up0 = torch.nn.functional.normalize(torch.randn(64, 3, dtype=torch.float64), dim=-1)
    sun0 = torch.nn.functional.normalize(torch.tensor([0.3, 0.5, 0.6], dtype=torch.float64), dim=0)
    _, t0 = _observation(z0, up0, sun0, 0.8)
    for rot in r:
        _, t = _observation(z0 @ rot.T, up0 @ rot.T, rot @ sun0, 0.8)
        assert torch.allclose(t, t0, atol=1e-12)


@pytest.mark.slow
def test_s2l2_is_pose_insensitive_and_the_duff_head_fails_on_its_plane():
    # 6 poses, 120 full-batch steps: a few seconds. Measured (this config): S2L2 band RMSE
    # ~0.05-0.07 at every pose, Duff 0.25-0.45, duff_linear 0.2-0.35.
    cfg = DirectionOnlyConfig(train_dirs=256, eval_dirs=256, width=32, depth=2, steps=120)
    torch.set_num_threads(1)
    rot = random_rotations(6, seed=0)
    res = {h: fit_direction_only(h, rot, config=cfg) for h in ("s2l2", "duff", "duff_linear")}
    s2l2_band = res["s2l2"]["duff_plane_rmse"]
    s2l2_sphere = res["s2l2"]["sphere_rmse"]
    # S2L2: no worse near the Duff plane than elsewhere (margin 1.6x) at every pose.
    assert bool((s2l2_band < 1.6 * s2l2_sphere).all())
    for head in ("duff", "duff_linear"):
        band = res[head]["duff_plane_rmse"]
        # The frame heads are clearly worse in the band than S2L2, pose by pose ...
        assert bool((band > 2.0 * s2l2_band).all()), (head, band, s2l2_band)
        # ... and their band error varies more across poses in absolute terms.
        assert mean_std(band)[1] > mean_std(s2l2_band)[1]


def test_pose_dataset_overrides_change_only_the_world_pose():
    from data_gen.config import load_dataset_config

    src = "configs/data/tiny.yaml"
    base = load_dataset_config(src)
    posed = load_dataset_config(src, pose_dataset_overrides(src, [10.0, -20.0, 30.0]))
    assert posed.world_pose.euler_xyz_deg == [10.0, -20.0, 30.0]
    assert base.world_pose.euler_xyz_deg == [0.0, 0.0, 0.0]
    assert posed.name == f"{base.name}_pose"
    posed.world_pose, posed.name, posed.source = base.world_pose, base.name, base.source
    assert posed == base
