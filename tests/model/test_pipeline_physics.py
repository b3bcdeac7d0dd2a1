"""PolarRadianceModel.forward in closed form, for every head.

With a field that is constant along each ray (σ the same everywhere, raw outputs a function of
the propagation direction z = −d only) and rays through the centre of the box [−1, 1]³, the
emission–absorption integral is exact: the chord is L = 2 / ‖d‖∞, the light behind the box
keeps T = exp(−σL), and the model must return

    to_camera( (1 − T) · head.linear(field(z), z) + T · head.linear(background(z), z) ).

``to_camera`` is checked against oracles written here from docs/conventions.md: for ``s2l2`` the
pole-free S2L2Inv at the camera frame, for the world-frame heads their Stokes (in the Duff or
θφ frame of z) rotated into the camera frame with ``rotate_stokes`` — which, validating, also
insists the two frames share z. A model that fed d instead of −d anywhere, dropped the
background's transmittance, or composited with the wrong weights, fails.
"""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from nesp_s2l2.fields.heads import HEAD_NAMES
from nesp_s2l2.frames import camera_frame, duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.model import TrainingCallbackLocation
from nesp_s2l2.model.pipeline import build_model
from nesp_s2l2.train.config import ModelConfig, SamplerConfig

SIGMA = 0.7
CHANNELS = 2


class _DirectionOnlyField(nn.Module):
    """σ constant, raw = a + B z: constant along a ray, different for every direction."""

    def __init__(self, num_outputs: int, seed: int) -> None:
        super().__init__()
        g = torch.Generator().manual_seed(seed)
        self.a = torch.randn(num_outputs, generator=g, dtype=torch.float64)
        self.b = torch.randn(3, num_outputs, generator=g, dtype=torch.float64)

    def raw(self, z: torch.Tensor) -> torch.Tensor:
        return self.a + z @ self.b

    def density(self, positions: torch.Tensor) -> torch.Tensor:
        return torch.full(positions.shape[:-1], SIGMA, dtype=positions.dtype)

    def forward(self, positions: torch.Tensor, z: torch.Tensor):
        return self.density(positions), self.raw(z)


class _Background(_DirectionOnlyField):
    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.raw(z)


def _model(head: str):
    model = build_model(
        ModelConfig(head=head, width=8, depth=1, skip=None, view_width=8, background=True),
        SamplerConfig(num_samples=7, occupancy=False, box_padding=0.0),
        torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]),
        CHANNELS,
    ).double()
    model.field = _DirectionOnlyField(model.head.num_outputs, 1)
    model.background = _Background(model.head.num_outputs, 2)
    return model


def _rays(n: int = 300):
    """Rays through the box centre: random directions and camera up vectors, and first a
    fan of 20 rays of one azimuth (and up +z) crossing the Duff frame's seam d_z = 0."""
    g = torch.Generator().manual_seed(0)
    d = torch.randn(n, 3, generator=g, dtype=torch.float64)
    up = torch.randn(n, 3, generator=g, dtype=torch.float64)
    d[:20] = torch.tensor([math.cos(0.4), math.sin(0.4), 0.0], dtype=torch.float64)
    d[:20, 2] = torch.linspace(-1e-3, 1e-3, 20, dtype=torch.float64)
    up[:20] = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    d = nn.functional.normalize(d, dim=-1)
    return -4.0 * d, d, camera_frame(d, nn.functional.normalize(up, dim=-1))


def _s2l2_inverse(r: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """docs/conventions.md: s1 + i s2 = Σ_m (r_{2m+5} + i r_{2m+6}) · ₂Y₂ₘ(F)/K, pole-free form."""
    m = (frames[..., :, 0] + 1j * frames[..., :, 1]) / math.sqrt(2)  # (N, 3)
    a, b, mz = m[..., 0] - 1j * m[..., 1], m[..., 0] + 1j * m[..., 1], m[..., 2]
    y = torch.stack((a * a / 2, a * mz, math.sqrt(1.5) * mz * mz, -b * mz, b * b / 2), -1)
    coeff = r[..., 1:11:2] + 1j * r[..., 2:11:2]  # (N, C, 5)
    c = (coeff * y[:, None, :]).sum(-1)
    return torch.stack((r[..., 0], c.real, c.imag, r[..., 11]), dim=-1)


def _expected(model, origins, d, frames):
    z = -d
    chord = 2.0 / d.abs().amax(-1)  # rays through the box centre
    trans = torch.exp(-SIGMA * chord)[:, None]
    lin = (1 - trans) * model.head.linear(model.field.raw(z), z) + trans * model.head.linear(
        model.background.raw(z), z
    )
    per_channel = lin.unflatten(-1, (CHANNELS, -1))
    name = model.head.name
    if name == "s2l2":
        stokes = _s2l2_inverse(per_channel, frames)
    else:
        world = (theta_phi_frame if name == "theta_phi" else duff_frame)(z)
        stokes = rotate_stokes(per_channel, world[:, None], frames[:, None])  # validates z
    return stokes, lin, 1 - trans[:, 0]


@pytest.mark.parametrize("head", HEAD_NAMES)
def test_forward_is_the_closed_form_of_a_ray_constant_field(head):
    model = _model(head)
    origins, d, frames = _rays()
    with torch.no_grad():
        out, stats = model(origins, d, frames)
    expected, lin, opacity = _expected(model, origins, d, frames)
    assert out.shape == (len(d), CHANNELS, 4)
    torch.testing.assert_close(stats["linear"], lin, rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(stats["opacity"], opacity, rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(out, expected, rtol=1e-10, atol=1e-12)
    assert stats["samples"] == 7 * len(d)
    # The field, the background and the opacity all matter (no term is negligible here).
    assert 0.3 < float(opacity.min()) and float(opacity.max()) < 0.95
    pol = out[..., 1:3].norm(dim=-1)
    assert float(pol.min()) > 1e-3  # linear polarization survives in every camera frame


def test_world_frame_heads_jump_across_their_seam_and_s2l2_does_not():
    """The same ray-constant field read through each head: across the Duff plane the Duff
    heads' camera-frame (s1, s2) jump (the frame flips), S2L2's and θφ's stay continuous."""
    origins, d, frames = _rays()
    below, above = 0, 19  # d_z from −1e-3 to +1e-3: neighbouring rays across z_z = 0
    steps = {}
    for head in HEAD_NAMES:
        with torch.no_grad():
            out, _ = _model(head)(origins, d, frames)
        steps[head] = float((out[above, :, 1:3] - out[below, :, 1:3]).norm(dim=-1).max())
    assert steps["s2l2"] < 0.02 and steps["theta_phi"] < 0.02, steps
    assert steps["duff"] > 0.05 and steps["duff_linear"] > 0.05, steps


def test_the_model_owns_its_loss_weights_and_training_policy():
    """The loss weighs s0..s3 with the weights the model was built with (zero weights on
    s1..s3: only the s0 error counts); train_stats reports the grid; the model's training
    callbacks run its grid schedule before each step (coarse warm-up sampling) and leave the
    warm-up after training."""
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    sampler = SamplerConfig(num_samples=8, warmup_samples=4, grid_resolution=4, grid_warmup=5)
    model = build_model(
        ModelConfig(width=8, depth=2, skip=None), sampler, box, 1, loss_weights=[1, 0, 0, 0]
    )
    pred = torch.zeros(3, 1, 4)
    target = torch.tensor([[[2.0, 5.0, -5.0, 9.0]]]).expand(3, 1, 4)
    assert float(model.loss(pred, target)) == pytest.approx(4.0 / 4)  # mean over 4 entries
    plain = build_model(ModelConfig(width=8, depth=2, skip=None), sampler, box, 1)
    assert float(plain.loss(pred, target)) == pytest.approx((4 + 25 + 25 + 81) / 4)
    assert "loss_weights" not in model.state_dict()  # from the config, not the checkpoint
    callbacks = model.get_training_callbacks(torch.Generator().manual_seed(0))
    where = TrainingCallbackLocation
    assert [c.where_to_run for c in callbacks] == [
        (where.BEFORE_TRAIN_ITERATION,),
        (where.AFTER_TRAIN,),
    ]
    for c in callbacks:
        c.run_callback_at_location(0, where.BEFORE_TRAIN_ITERATION)
    assert model.warming_up
    assert model.train_stats() == {"occupied_fraction": 1.0, "grid_reseeds": 0}
    for c in callbacks:
        c.run_callback_at_location(0, where.AFTER_TRAIN_ITERATION)  # none runs there
    assert model.warming_up
    for c in callbacks:
        c.run_callback_at_location(1, where.AFTER_TRAIN)
    assert not model.warming_up
    with pytest.raises(ValueError, match=r"loss_weights: needs 4 weights .*got \[1.0, 2.0\]"):
        build_model(ModelConfig(width=8, depth=2, skip=None), sampler, box, 1, loss_weights=[1, 2])
