"""Singular-band metrics on images with a known seam."""

from __future__ import annotations

import math

import pytest
import torch

from nesp_s2l2.data.poses import look_at
from nesp_s2l2.data.rays import pixel_directions
from nesp_s2l2.eval.metrics import MetricAccumulator, psnr
from nesp_s2l2.frames import camera_frame
from nesp_s2l2.sky import rayleigh_sky


def _horizon_view(size=32, azimuth_deg=30.0):
    az = math.radians(azimuth_deg)
    pos = torch.tensor([4 * math.cos(az), 4 * math.sin(az), 0.0])
    c2w = look_at(pos, torch.zeros(3))
    d = pixel_directions(c2w, size, size, math.radians(40))
    frames = camera_frame(d, c2w[:3, 1].expand_as(d))
    sun = torch.tensor([0.3, -0.4, 0.6], dtype=torch.float64)
    gt = rayleigh_sky(d, frames, sun)[:, :, None, :]  # (H, W, 1, 4), smooth everywhere
    return d, frames, gt


def test_psnr():
    assert psnr(1e-2) == pytest.approx(20.0)
    assert psnr(0.0) == math.inf


def test_ground_truth_has_no_jump_and_a_duff_seam_is_detected():
    d, frames, gt = _horizon_view()
    acc = MetricAccumulator(2.0)
    acc.add(gt.clone(), gt, d)
    m = acc.result("duff_plane")
    assert m["s0_psnr"] == math.inf and m["band_rmse"] == 0.0
    assert m["jump_score"] == pytest.approx(m["gt_jump_score"])
    assert 0.8 < m["gt_jump_score"] < 1.25  # a smooth field: the seam pair is ordinary
    assert m["jump_excess"] == pytest.approx(m["gt_jump_excess"]) and abs(m["jump_excess"]) < 0.05
    assert m["bands"]["poles"]["jump_score"] is None  # horizontal view: no pole in sight

    # A sign flip of (s1, s2) below the plane: what the Duff frame does to a field that is
    # continuous in the network at propagation azimuth 45° (in general: a rotation by −4ψ).
    z = -d
    pred = gt.clone()
    below = z[..., 2] < 0
    pred[below, :, 1:3] *= -1
    acc = MetricAccumulator(2.0)
    acc.add(pred, gt, d)
    m = acc.result("duff_plane")
    assert m["jump_score"] > 3.0
    assert m["jump_excess"] > 0.5
    assert m["band_rmse"] > 0 and m["outside_rmse"] > 0


def test_constant_error_gives_closed_form_metrics():
    # pred = gt + δ in s1 on every pixel and channel: s1 RMSE δ, the (s1, s2) RMSE δ/√2 in
    # and outside the band, the jump statistics of the ground truth (steps are unchanged),
    # and Stokes PSNR of the mean squared error δ²/4.
    d, _, gt = _horizon_view(size=16)
    gt = gt.expand(16, 16, 3, 4).clone()
    gt[..., 1, :] *= 0.5  # channels differ
    delta = 0.1
    pred = gt.clone()
    pred[..., 1] += delta
    acc = MetricAccumulator(3.0)
    acc.add(pred, gt, d)
    m = acc.result("duff_plane")
    assert m["s1_rmse"] == pytest.approx(delta) and m["s2_rmse"] == 0.0
    assert m["s0_psnr"] == math.inf
    assert m["stokes_psnr"] == pytest.approx(psnr(delta**2 / 4))
    assert m["band_rmse"] == pytest.approx(delta / math.sqrt(2))
    assert m["outside_rmse"] == pytest.approx(delta / math.sqrt(2))
    assert m["bands"]["duff_plane"]["band_pixels"] > 0
    assert m["jump_score"] == pytest.approx(m["gt_jump_score"])
    assert m["jump_excess"] == pytest.approx(m["gt_jump_excess"])
    # The band is |elevation| < 3°: its pixels are exactly those.
    elevation = torch.rad2deg(torch.asin((-d[..., 2]).clamp(-1, 1)))
    assert m["bands"]["duff_plane"]["band_pixels"] == 3 * int((elevation.abs() < 3.0).sum())
