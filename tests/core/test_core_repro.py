"""The Section 4.3 / 5.1 reproductions: Fig. 5 continuity and Fig. 6(c) pose independence."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from nesp_s2l2.experiments.fig5 import motion_frames, run_fig5, write_fig5
from nesp_s2l2.experiments.fig6c import (
    METHODS,
    analytic_s1,
    markdown_table,
    run_fig6c,
    world_poses,
    write_fig6c,
)
from nesp_s2l2.rotations import axis_angle_matrix, rot_x, rot_y, rot_z, spherical_fibonacci

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _is_rotation(m: torch.Tensor) -> bool:
    eye = torch.eye(3, dtype=m.dtype)
    return bool(
        torch.allclose(m.mT @ m, eye.expand_as(m), atol=1e-12)
        and torch.allclose(torch.linalg.det(m), torch.ones(m.shape[:-2], dtype=m.dtype))
    )


def test_rotation_helpers():
    a = torch.tensor(0.3, dtype=torch.float64)
    for axis, fn in zip(torch.eye(3, dtype=torch.float64), (rot_x, rot_y, rot_z), strict=True):
        torch.testing.assert_close(axis_angle_matrix(axis, a), fn(a))
        assert _is_rotation(fn(a))
    # Right-handed: Rz turns x̂ towards ŷ, Ry turns ẑ towards x̂, Rx turns ŷ towards ẑ.
    assert float(rot_z(a)[1, 0]) > 0 and float(rot_y(a)[0, 2]) > 0 and float(rot_x(a)[2, 1]) > 0
    dirs = spherical_fibonacci(200)
    torch.testing.assert_close(dirs.norm(dim=-1), torch.ones(200, dtype=torch.float64))
    assert abs(float(dirs.mean(0).norm())) < 1e-2  # near-uniform: no net direction
    with pytest.raises(ValueError, match="^n:"):
        spherical_fibonacci(0)


@pytest.mark.parametrize("motion", [1, 2])
def test_motions_are_continuous_loops_of_rotations(motion):
    lam = torch.linspace(0, 2 * math.pi, 2001, dtype=torch.float64)
    frames = motion_frames(motion, lam)
    assert _is_rotation(frames)
    step = (frames[1:] - frames[:-1]).flatten(1).norm(dim=-1)
    assert float(step.max()) < 4 * float(lam[1] - lam[0])  # no jump anywhere (λ = π included)
    # Closed loop of spin-2 states: motion 1 returns to its frame, motion 2 to its frame
    # turned by π about z (Ry(π) vs Rx(−π)), which leaves every Stokes vector unchanged.
    turn = rot_z(0.0 if motion == 1 else math.pi)
    torch.testing.assert_close(frames[0] @ turn, frames[-1])
    with pytest.raises(ValueError, match="^motion:"):
        motion_frames(3, lam)


def test_motion_singular_points_follow_the_paper_text():
    lam = torch.tensor([0.0, math.pi / 2, math.pi, 3 * math.pi / 2], dtype=torch.float64)
    z1 = motion_frames(1, lam)[..., :, 2]
    h = math.sqrt(0.5)
    expected = torch.tensor([[0, 0, 1], [h, h, 0], [0, 0, -1], [-h, -h, 0]], dtype=torch.float64)
    torch.testing.assert_close(z1, expected, atol=1e-15, rtol=0)
    z2 = motion_frames(2, lam)[..., :, 2]
    expected2 = torch.tensor([[0, 0, -1], [1, 0, 0], [0, 0, 1], [0, 1, 0]], dtype=torch.float64)
    torch.testing.assert_close(z2, expected2, atol=1e-15, rtol=0)


def test_fig5_s2l2_continuous_frame_fields_jump():
    coarse, fine = run_fig5(600), run_fig5(1200)
    for motion in (1, 2):
        # S2L2: largest jump ∝ step (halving the step halves it).
        ratio = fine.jumps[motion]["s2l2"] / coarse.jumps[motion]["s2l2"]
        assert 0.45 < ratio < 0.55, (motion, ratio)
        assert coarse.jumps[motion]["s2l2"] < 2 * coarse.step
        # |r1..r10| = |(s1, s2)| = 1 along the whole motion (norm identity).
        norms = coarse.curves[motion]["s2l2"].norm(dim=-1)
        torch.testing.assert_close(norms, torch.ones_like(norms))
    for res in (coarse, fine):
        # θφ jumps on motion 2, Duff on motion 1: a sign flip of (s1, s2) = (1, 0), size 2.
        assert res.jumps[2]["theta_phi"] > 1.9
        assert res.jumps[1]["duff"] > 1.9
        # ... and each is continuous on the other motion (θφ on motion 1 by coincidence).
        assert res.jumps[1]["theta_phi"] < 2 * res.step
        assert res.jumps[2]["duff"] < 2 * res.step


@pytest.mark.slow
def test_fig5_outputs_written(tmp_path):
    paths = write_fig5(run_fig5(50), tmp_path / "out")
    assert paths["figure"].read_bytes()[:8] == PNG_MAGIC
    table = paths["table"].read_text()
    assert "| 1 |" in table and "| 2 |" in table and "S2L2" in table
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["fig5.png", "fig5_jumps.md"]


def test_world_poses_are_the_paper_grid():
    poses = world_poses(200, 100)
    assert poses.shape == (20000, 3, 3)
    assert _is_rotation(poses)
    # angle j = 0 is the identity for every axis
    torch.testing.assert_close(poses[::100], torch.eye(3, dtype=torch.float64).expand(200, 3, 3))
    with pytest.raises(ValueError, match="num_dirs"):
        world_poses(0, 10)


@pytest.fixture(scope="module")
def fig6c_results():
    return [run_fig6c(d) for d in (30.0, 90.0)]  # the paper's 20,000 poses, float64


@pytest.mark.slow
def test_fig6c_s2l2_is_pose_independent_and_exact(fig6c_results):
    for res in fig6c_results:
        assert res.num_poses == 20000
        delta = math.radians(res.delta_deg)
        for method in ("s2l2", "s2l2_renorm"):
            std = res.std(method)
            assert float(std.max()) < 1e-14, (method, std)  # paper: std < 1e-14
            mean = res.mean(method)
            assert abs(float(mean[0]) - analytic_s1(method, delta)) < 1e-14
            assert abs(float(mean[1])) < 1e-15
        assert abs(analytic_s1("s2l2", delta) - math.cos(delta / 4) ** 4) == 0


@pytest.mark.slow
def test_fig6c_frame_fields_depend_on_the_pose(fig6c_results):
    for res in fig6c_results:
        for method in ("theta_phi", "duff", "mitsuba_camera"):
            std = res.std(method)
            assert float(std.min()) > 0.05, (res.delta_deg, method, std)
            # and their mean is further from parallel transport than S2L2's
            err = abs(float(res.mean(method)[0]) - 1)
            assert err > abs(float(res.mean("s2l2")[0]) - 1)
        # renormalization brings S2L2 to parallel transport within (1 + δ⁴/256)-ish
        delta = math.radians(res.delta_deg)
        assert abs(float(res.mean("s2l2_renorm")[0]) - 1) < delta**4 / 200


@pytest.mark.slow
def test_fig6c_table_and_figure(fig6c_results, tmp_path):
    table = markdown_table(fig6c_results)
    for label in ("θφ frame", "Duff frame", "Mitsuba camera frame", "S2L2 renormalized"):
        assert label in table
    assert "-0.000000" not in table
    assert table.count("\n| 30° |") == len(METHODS) + 1
    paths = write_fig6c(fig6c_results, tmp_path)
    assert paths["figure"].read_bytes()[:8] == PNG_MAGIC
    assert paths["table"].read_text() == table
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_fig6c_rejects_bad_delta():
    with pytest.raises(ValueError, match="^delta_deg:"):
        run_fig6c(180.0, 2, 2)


def test_fig6c_every_method_converges_at_second_order_for_small_delta():
    """Sanity of the conventional pipeline: as δ → 0 every method tends to (1, 0), its error
    shrinking as δ² (δ ten times smaller: error a hundred times smaller); S2L2 is
    cos⁴(δ/4) exactly and renormalized S2L2 exact to rounding."""
    small, large = run_fig6c(0.01, 20, 10), run_fig6c(0.1, 20, 10)
    for method in METHODS:
        err_small = np.abs(small.mean(method).numpy() - [1.0, 0.0]).max()
        err_large = np.abs(large.mean(method).numpy() - [1.0, 0.0]).max()
        assert err_small < 1e-5, (method, err_small)  # measured at most 2.3e-7 (θφ)
        if method == "s2l2_renorm":
            assert err_small < 1e-12 and err_large < 1e-12
        else:
            assert 70 < err_large / err_small < 140, (method, err_small, err_large)
        if method == "s2l2":
            assert err_small == pytest.approx(1 - math.cos(math.radians(0.01) / 4) ** 4)
