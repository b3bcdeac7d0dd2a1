"""Numerical stability at the singular directions and float32/float64 agreement."""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.eval.stability import (
    SINGULAR_CASES,
    continuity_check,
    gradient_check,
    precision_agreement,
    singular_directions,
)
from nesp_s2l2.fields.heads import HEAD_NAMES


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("case", SINGULAR_CASES)
def test_s2l2_gradients_are_finite_exactly_at_singular_directions(case, dtype):
    for polarized in (True, False):
        r = gradient_check("s2l2", singular_directions(case, dtype), polarized)
        assert r["nonfinite_raw"] == r["nonfinite_dir"] == r["nonfinite_output"] == 0
        assert r["max_grad_raw"] > 0  # a real gradient, not a masked one


def test_project_frame_heads_stay_finite_but_a_textbook_theta_phi_frame_does_not():
    for head in HEAD_NAMES:
        for case in SINGULAR_CASES:
            r = gradient_check(head, singular_directions(case, torch.float32))
            assert r["nonfinite_raw"] == r["nonfinite_dir"] == 0, (head, case)
    # θ = acos(z_z): acos has an infinite derivative at ±1, times sin θ = 0: ∞·0 = NaN.
    for case in ("+z", "-z"):
        r = gradient_check("theta_phi_textbook", singular_directions(case))
        assert r["nonfinite_dir"] > 0


def test_theta_phi_direction_gradient_grows_as_one_over_distance_to_the_pole():
    from nesp_s2l2.eval.stability import near_singular_directions

    g = [
        gradient_check("theta_phi", near_singular_directions("+z", e)[0])["max_grad_dir"]
        for e in (1e-3, 1e-5)
    ]
    assert 50 < g[1] / g[0] < 200  # ~100 = ratio of the distances
    s = [
        gradient_check("s2l2", near_singular_directions("+z", e)[0])["max_grad_dir"]
        for e in (1e-3, 1e-5)
    ]
    assert s[1] / s[0] < 1.1


def test_s2l2_is_continuous_across_every_set_and_frame_heads_jump_at_theirs():
    for case in SINGULAR_CASES:
        a, b = continuity_check("s2l2", case, 1e-3), continuity_check("s2l2", case, 1e-5)
        assert b < 2e-4 and 50 < a / b < 200  # O(ε): only the observation frames move
    for head, case in (
        ("duff", "xy_plane"),
        ("duff_linear", "xy_plane"),
        ("theta_phi", "+z"),
        ("theta_phi", "-z"),
    ):
        assert continuity_check(head, case, 1e-6) > 0.1, (head, case)  # a seam, for any ε
    assert continuity_check("duff", "+z", 1e-6) < 1e-4  # the Duff frame is smooth at ±z


@pytest.mark.slow
def test_float32_and_float64_training_agree():
    # Measured (20 steps, s2l2): |ΔPSNR| 2e-5 dB, Stokes RMSE 2e-6 relative, parameters
    # 0.02 % apart (rounding differences grow with the steps: 0.5 % after 60 steps).
    torch.set_num_threads(1)
    r = precision_agreement("s2l2", steps=20, size=8, batch=128)
    assert r["nonfinite"] == 0
    assert r["psnr_diff_db"] < 0.01
    assert r["stokes_rmse_rel_diff"] < 1e-3
    assert r["param_rel_diff"] < 0.01
