"""The seam-limit metric (:mod:`nesp_s2l2.eval.seam_limit`) against analytic predictions.

The scene is a field of linear polarization whose electric field is a fixed world vector e
projected onto each ray's transverse plane: continuous in every camera frame, polarized
everywhere, and seen by a horizontal camera at a world azimuth where the two Duff branches
differ by a large turn. Predictions are functions of the probe and pixel rays, written here
from first principles (the Duff formula with its branch forced, the Stokes vector of a field
direction), not with the library's frame code: an independent oracle.
"""

from __future__ import annotations

import math

import pytest
import torch

from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.types import View
from nesp_s2l2.eval.metrics import MetricAccumulator
from nesp_s2l2.eval.seam_limit import PROBE_OFFSET, SeamLimitAccumulator, seam_probes

E_FIELD = torch.tensor([0.6, -0.3, 0.74], dtype=torch.float64)


def _look_at(azimuth: float, pitch: float = 0.0) -> torch.Tensor:
    """``(4, 4)`` OpenGL c2w at the origin looking along world azimuth ``azimuth`` (rad),
    tilted up by ``pitch``; world z up."""
    fwd = torch.tensor(
        [math.cos(azimuth) * math.cos(pitch), math.sin(azimuth) * math.cos(pitch), math.sin(pitch)],
        dtype=torch.float64,
    )
    right = torch.linalg.cross(fwd, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64))
    right = right / right.norm()
    up = torch.linalg.cross(right, fwd)
    c2w = torch.eye(4, dtype=torch.float64)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2] = right, up, -fwd
    c2w[:3, 3] = torch.tensor([0.0, 0.0, 0.0])
    return c2w


def _field_stokes(directions: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """``(..., 4)`` Stokes in ``frames`` ``(..., 3, 3)`` of fully linearly polarized light of
    unit intensity whose field is E_FIELD projected on the transverse plane of ``directions``
    (DoLP 0.6 + 0.3 d_x: smooth, never zero)."""
    ex = (frames[..., :, 0] * E_FIELD).sum(-1)
    ey = (frames[..., :, 1] * E_FIELD).sum(-1)
    psi = torch.atan2(ey, ex)
    rho = 0.6 + 0.3 * directions[..., 0]
    one = torch.ones_like(rho)
    return torch.stack((one, rho * torch.cos(2 * psi), rho * torch.sin(2 * psi), 0 * one), -1)


def _duff_branch(z: torch.Tensor, sign: float) -> torch.Tensor:
    """The Duff et al. formula with its branch forced to ``sign`` (continuous across the
    plane z_z = 0, singular only at z = −sign ẑ): ``(..., 3, 3)`` columns x, y, z."""
    nx, ny, nz = z.unbind(-1)
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    x = torch.stack((1 + sign * nx * nx * a, sign * b, -sign * nx), -1)
    y = torch.stack((b, sign + ny * ny * a, -ny), -1)
    return torch.stack((x, y, z), -1)


def _reexpress(stokes: torch.Tensor, frame_from: torch.Tensor, frame_to: torch.Tensor):
    """Stokes of the same light in another frame about the same z: the field angle in
    ``frame_to`` is the angle in ``frame_from`` minus the angle of frame_to's x in it."""
    cx = (frame_to[..., :, 0] * frame_from[..., :, 0]).sum(-1)
    cy = (frame_to[..., :, 0] * frame_from[..., :, 1]).sum(-1)
    turn = torch.atan2(cy, cx)
    c, s = torch.cos(2 * turn), torch.sin(2 * turn)
    s1 = c * stokes[..., 1] + s * stokes[..., 2]
    s2 = -s * stokes[..., 1] + c * stokes[..., 2]
    return torch.stack((stokes[..., 0], s1, s2, stokes[..., 3]), -1)


def _duff_head(blend: float):
    """A continuous Duff-frame head: its output f is the light in the upper branch's frame
    (weight ``blend``) and in the lower branch's frame (1 − blend), both continuous across
    the plane; rendered, f is read in the ACTUAL Duff frame (branch by the sign of z_z)."""

    def predict(directions: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
        z = -directions
        truth = _field_stokes(directions, frames)
        upper, lower = _duff_branch(z, 1.0), _duff_branch(z, -1.0)
        f = blend * _reexpress(truth, frames, upper) + (1 - blend) * _reexpress(
            truth, frames, lower
        )
        actual = torch.where((z[..., 2] >= 0)[..., None, None], upper, lower)
        return _reexpress(f, actual, frames)

    return predict


def _no_flip_head(directions: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """The mutant "Duff without the frame flip": the upper branch everywhere, with a smooth
    error."""
    z = -directions
    upper = _duff_branch(z, 1.0)
    f = _reexpress(_field_stokes(directions, frames), frames, upper)
    f = f + 0.03 * torch.stack((0 * z[..., 0], z[..., 0], z[..., 1] + 0.5, 0 * z[..., 0]), -1)
    return _reexpress(f, upper, frames)


def _smooth_error(directions: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """A continuous camera-frame prediction (an S2L2-like field): the truth plus a smooth
    error."""
    err = 0.04 * torch.stack(
        (
            0 * directions[..., 0],
            directions[..., 1],
            directions[..., 0] - 0.3,
            0 * directions[..., 0],
        ),
        -1,
    )
    return _field_stokes(directions, frames) + err


def _view(azimuth: float = math.radians(50.0), pitch: float = 0.0, size: int = 24) -> View:
    c2w = _look_at(azimuth, pitch)
    view = View("v", c2w, size, size, math.radians(40.0))
    rays = view_rays(view, torch.float64)
    gt = _field_stokes(rays.directions, rays.camera_frames).reshape(size, size, 1, 4)
    return View("v", c2w, size, size, math.radians(40.0), stokes=gt)


def _score(view: View, predict) -> dict:
    """The metrics of prediction function ``predict(directions, frames) -> (..., 4)``."""
    rays = view_rays(view, torch.float64)
    h, w = view.height, view.width
    pixels = predict(rays.directions, rays.camera_frames).reshape(h, w, 1, 4)
    acc = MetricAccumulator(2.0)
    acc.add(pixels, view.stokes, rays.directions.reshape(h, w, 3))
    outside = acc.result()["outside_rmse"]
    probes = seam_probes(view)
    limit = SeamLimitAccumulator()
    d, f = probes.directions.double(), probes.camera_frames.double()
    limit.add(probes, predict(d, f)[:, None, :])
    return {**limit.result(outside), "outside_rmse": outside}


def test_probes_straddle_the_plane_between_their_pixels():
    view = _view()
    probes = seam_probes(view)
    rays = view_rays(view, torch.float64)
    d = rays.directions.reshape(24, 24, 3)
    vertical = (d[:-1, :, 2] > 0) != (d[1:, :, 2] > 0)
    horizontal = (d[:, :-1, 2] > 0) != (d[:, 1:, 2] > 0)
    assert len(probes) == 2 * int(vertical.sum() + horizontal.sum()) > 0
    dz = probes.directions[:, 2].double()
    assert bool((dz[0::2] > 0).all()) and bool((dz[1::2] <= 0).all())
    pitch = math.radians(40.0) / 24
    assert float(dz.abs().max()) < 2 * PROBE_OFFSET * pitch
    # the probe frames are the camera frames of the probe rays (z = −d)
    assert torch.allclose(probes.camera_frames[..., :, 2], -probes.directions, atol=1e-6)


def test_ground_truth_is_seam_free_and_the_floor_is_positive():
    m = _score(_view(), lambda d, f: _field_stokes(d, f))
    assert m["seam_limit_pairs"] > 0
    assert m["seam_limit_rmse"] < 1e-3 and abs(m["seam_limit_excess"]) < 2e-3
    assert m["seam_limit_jump"] < 1e-4
    # at this azimuth the Duff branches differ by a visible turn: the floor is large
    assert m["seam_limit_floor"] > 0.1


@pytest.mark.parametrize("blend", [0.0, 0.25, 0.5, 0.8, 1.0])
def test_no_continuous_duff_head_goes_below_the_floor(blend):
    m = _score(_view(), _duff_head(blend))
    assert m["seam_limit_rmse"] >= m["seam_limit_floor"] * (1 - 1e-3)
    if blend == 0.5:  # the midpoint of the two branches reaches the floor
        assert m["seam_limit_rmse"] == pytest.approx(m["seam_limit_floor"], rel=2e-3)
    if blend in (0.0, 1.0):  # right on one side: the prediction jumps across the plane
        assert m["seam_limit_jump"] > 0.3


def test_a_smeared_duff_flip_cannot_escape():
    """A Duff head that bends its output from one branch to the other over several pixels
    (a steep sigmoid of z_z) is still wrong at the plane itself."""

    def smeared(directions, frames):
        w = torch.sigmoid(-directions[..., 2] / math.radians(2.0))[..., None]
        return w * _duff_head(1.0)(directions, frames) + (1 - w) * _duff_head(0.0)(
            directions, frames
        )

    m = _score(_view(), smeared)
    assert m["seam_limit_rmse"] >= m["seam_limit_floor"] * (1 - 1e-3)
    # right away from the plane, wrong at it: the excess over its own outside error
    assert m["outside_rmse"] < 0.3 * m["seam_limit_rmse"]
    assert m["seam_limit_excess"] > 0.3


@pytest.mark.parametrize("predict", [_no_flip_head, _smooth_error], ids=["no_flip", "smooth"])
def test_continuous_predictions_score_as_seam_free(predict):
    m = _score(_view(), predict)
    assert m["seam_limit_jump"] < 1e-3
    assert abs(m["seam_limit_excess"]) < 0.05
    assert m["seam_limit_rmse"] < 0.5 * m["seam_limit_floor"]


def test_a_view_that_does_not_cross_the_plane_has_no_probes():
    assert seam_probes(_view(pitch=math.radians(60.0))) is None
    acc = SeamLimitAccumulator()
    assert acc.result(0.1)["seam_limit_rmse"] is None


def test_masked_pixels_give_no_probes():
    view = _view()
    mask = torch.ones(24, 24, 1, 4, dtype=torch.bool)
    mask[:, :12, :, 1] = False  # s1 not observed on the left half
    masked = View(view.name, view.c2w, 24, 24, view.fov_x, stokes=view.stokes, mask=mask)
    full, half = seam_probes(view), seam_probes(masked)
    assert 0 < len(half) < len(full)
    assert bool((half.directions @ view.c2w[:3, 0].float() > -1e-3).all())  # right half only


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="offset"):
        seam_probes(_view(), offset=0.7)
    bare = View("bare", _look_at(0.3), 8, 8, 0.7)
    with pytest.raises(ValueError, match="bare"):
        seam_probes(bare)
    probes = seam_probes(_view())
    with pytest.raises(ValueError, match="pred"):
        SeamLimitAccumulator().add(probes, torch.zeros(3, 1, 4))
