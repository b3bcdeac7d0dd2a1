"""The model of an unbounded scene (``sampler.contraction``: inf or l2).

In closed form: a field of constant density σ along whole rays leaves the background
exp(−σ · t_far) of the light whatever the ray, t_far = far × the box's longest side (the δ
of the samples are world lengths that tile each ray). Away from the closed form: an opaque
ball outside the box is seen by the unbounded model at its place and not by the bounded one,
and the unbounded pipeline trains a few steps with its contracted occupancy grid without a
NaN anywhere.
"""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from nesp_s2l2.frames import camera_frame
from nesp_s2l2.model.pipeline import build_model
from nesp_s2l2.render.samplers import uncontract
from nesp_s2l2.train.config import ModelConfig, SamplerConfig, config_from_dict

BOX = torch.tensor([[-1.0, -1.0, -0.5], [1.0, 1.0, 0.5]])  # longest side 2
TINY = ModelConfig(width=8, depth=1, skip=None, view_width=8, background=True)


def _rays(n: int, seed: int = 0):
    """Cameras 5–6 units from the centre on a ring, looking about at it."""
    g = torch.Generator().manual_seed(seed)
    az = torch.rand(n, generator=g) * 2 * math.pi
    o = torch.stack((torch.cos(az), torch.sin(az), 0.2 * torch.randn(n, generator=g)), -1)
    o = o * (5 + torch.rand(n, 1, generator=g))
    d = nn.functional.normalize(-o + 0.8 * torch.randn(n, 3, generator=g), dim=-1)
    up = nn.functional.normalize(torch.randn(n, 3, generator=g), dim=-1)
    return o, d, camera_frame(d, up)


class _ConstantField(nn.Module):
    """σ constant, raw outputs a constant: the light of a ray is (1 − T)·field + T·background."""

    def __init__(self, num_outputs: int, sigma: float, value: float) -> None:
        super().__init__()
        self.sigma, self.value, self.num_outputs = sigma, value, num_outputs

    def density(self, positions: torch.Tensor) -> torch.Tensor:
        return torch.full(positions.shape[:-1], self.sigma, dtype=positions.dtype)

    def forward(self, positions: torch.Tensor, z: torch.Tensor):
        raw = torch.full((len(positions), self.num_outputs), self.value, dtype=positions.dtype)
        return self.density(positions), raw


class _Background(nn.Module):
    def __init__(self, num_outputs: int, value: float) -> None:
        super().__init__()
        self.value, self.num_outputs = value, num_outputs

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return torch.full((len(z), self.num_outputs), self.value, dtype=z.dtype)


def test_sampler_config_names_the_scene_and_checks_it():
    default = SamplerConfig()
    assert default.contraction == "none" and default.grid_refresh == "random"
    with pytest.raises(ValueError, match="sampler.contraction"):
        config_from_dict({"sampler": {"contraction": "sphere"}})
    with pytest.raises(ValueError, match="sampler.far"):
        config_from_dict({"sampler": {"contraction": "inf", "far": 0.5}})
    with pytest.raises(ValueError, match="sampler.outer_samples"):
        config_from_dict({"sampler": {"contraction": "inf", "outer_samples": 0}})
    with pytest.raises(ValueError, match="sampler.grid_refresh"):
        config_from_dict({"sampler": {"grid_refresh": "all"}})


@pytest.mark.parametrize("contraction", ["inf", "l2"])
def test_a_constant_density_leaves_exp_minus_sigma_far_to_the_background(contraction):
    far, sigma = 50.0, 0.004  # t_far = 100 world units: T = exp(−0.4) on every ray
    model = build_model(
        TINY,
        SamplerConfig(
            contraction=contraction,
            far=far,
            num_samples=16,
            outer_samples=16,
            occupancy=False,
            box_padding=0.0,
        ),
        BOX,
        1,
    ).double()
    k = model.head.num_outputs
    model.field = _ConstantField(k, sigma, 0.3)
    model.background = _Background(k, -0.2)
    o, d, frames = _rays(300)
    with torch.no_grad():
        lin, stats = model.render_linear(o.double(), d.double())
    t = math.exp(-sigma * far * 2.0)
    torch.testing.assert_close(stats["opacity"], torch.full((300,), 1 - t, dtype=torch.float64))
    z = -d.double()
    expected = (1 - t) * model.head.linear(torch.full((300, k), 0.3).double(), z) + t * (
        model.head.linear(torch.full((300, k), -0.2).double(), z)
    )
    torch.testing.assert_close(lin, expected)
    # the bounded model of the same field only sees the chord through the box
    bounded = build_model(TINY, SamplerConfig(occupancy=False, box_padding=0.0), BOX, 1).double()
    bounded.field, bounded.background = model.field, model.background
    with torch.no_grad():
        _, box_stats = bounded.render_linear(o.double(), d.double())
    assert float(box_stats["opacity"].max()) <= 1 - math.exp(-sigma * 3.0) + 1e-12  # diagonal


def test_a_ball_outside_the_box_is_seen_only_through_the_contraction():
    """An opaque ball (radius 1) 4 units from the box centre, seen from a camera on the
    other side of the box: the unbounded model stops the rays that meet it (opacity ≈ 1),
    passes the others; the bounded model sees nothing there."""
    centre = torch.tensor([4.0, 0.0, 0.0])
    g = torch.Generator().manual_seed(3)
    n = 300
    o = torch.tensor([-6.0, 0.0, 0.0]).expand(n, 3)
    target = centre + torch.randn(n, 3, generator=g) * torch.tensor([0.0, 1.0, 1.0])
    d = nn.functional.normalize(target - o, dim=-1)
    along = ((centre - o) * d).sum(-1)
    miss = ((o + along[:, None] * d) - centre).norm(dim=-1)  # closest approach to the centre

    class _Ball(_ConstantField):  # the density of a world-space ball, from the field's inputs
        def __init__(self, num_outputs: int, box: torch.Tensor, contracted: bool) -> None:
            super().__init__(num_outputs, 0.0, 0.5)
            self.box, self.contracted = box, contracted

        def density(self, positions: torch.Tensor) -> torch.Tensor:
            x = uncontract(2.0 * positions, "inf") if self.contracted else positions
            world = self.box[0] + (x + 1) * 0.5 * (self.box[1] - self.box[0])
            return 50.0 * ((world - centre).norm(dim=-1) < 1.0).to(positions.dtype)

    opacity = {}
    for contraction in ("inf", "none"):
        sampler = SamplerConfig(contraction=contraction, outer_samples=256, occupancy=False)
        model = build_model(TINY, sampler, BOX, 1)
        model.field = _Ball(model.head.num_outputs, model.aabb, contraction != "none")
        with torch.no_grad():
            opacity[contraction] = model.render_linear(o, d)[1]["opacity"]
    hits, passes = miss < 0.7, miss > 1.3
    assert int(hits.sum()) > 50 and int(passes.sum()) > 30
    assert float(opacity["inf"][hits].min()) > 0.99
    assert float(opacity["inf"][passes].max()) < 1e-6
    assert float(opacity["none"].max()) < 1e-6


@pytest.mark.parametrize("contraction", ["inf", "l2"])
def test_the_unbounded_pipeline_trains_a_few_steps_without_nan(contraction):
    torch.manual_seed(0)
    sampler = SamplerConfig(
        contraction=contraction,
        num_samples=16,
        warmup_samples=8,
        outer_samples=16,
        grid_resolution=16,
        grid_warmup=2,
        grid_update_every=2,
        grid_update_fraction=0.5,
    )
    model = build_model(ModelConfig(width=16, depth=2, skip=None, view_width=16), sampler, BOX, 3)
    assert model.grid.contraction == contraction
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    gen = torch.Generator().manual_seed(1)
    o, d, frames = _rays(128, 4)
    target = torch.rand(128, 3, 4, generator=gen) * torch.tensor([1.0, 0.2, 0.2, 0.05])
    losses = []
    for step in range(8):
        model.before_train_step(step, gen)
        pred, stats = model(o, d, frames, True, gen)
        loss = model.loss(pred, target)
        opt.zero_grad()
        loss.backward()
        assert all(
            bool(torch.isfinite(p.grad).all()) for p in model.parameters() if p.grad is not None
        )
        opt.step()
        losses.append(float(loss.detach()))
        assert stats["samples"] > 0 and bool(torch.isfinite(pred).all())
    assert losses[-1] < losses[0]
    assert 0.0 < model.train_stats()["occupied_fraction"] <= 1.0
    model.end_training()
    with torch.no_grad():
        pred, stats = model(o, d, frames)  # rendering: bin centres, the grid in use
    assert bool(torch.isfinite(pred).all()) and bool((stats["opacity"] <= 1).all())


def _trained_distortion(weight: float) -> tuple[float, float]:
    """The tiny unbounded pipeline trained 25 steps from one initial state with the distortion
    loss at ``weight``: (the mean distortion of its rays after, the loss's distortion term
    at the first step divided by its weight, or 0)."""
    torch.manual_seed(0)
    sampler = SamplerConfig(contraction="inf", num_samples=16, outer_samples=16, occupancy=False)
    model = build_model(
        ModelConfig(width=16, depth=2, skip=None, view_width=16, density_bias=0.0),
        sampler,
        BOX,
        3,
        distortion_weight=weight,
    )
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    gen = torch.Generator().manual_seed(1)
    o, d, frames = _rays(128, 4)
    target = torch.rand(128, 3, 4, generator=gen) * torch.tensor([1.0, 0.2, 0.2, 0.05])
    first = 0.0
    for step in range(25):
        pred, stats = model(o, d, frames, True, torch.Generator().manual_seed(step))
        loss = model.loss(pred, target, stats=stats)
        if step == 0 and weight > 0:
            data_term = ((pred - target) ** 2).mean()
            first = float((loss - data_term).detach()) / weight
            torch.testing.assert_close(
                loss - data_term, weight * stats["distortion"].mean(), rtol=1e-6, atol=0
            )
            assert stats["distortion"].shape == (128,) and bool((stats["distortion"] >= 0).all())
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.distortion_weight = 1.0  # so that the render statistics report it, for both
    pred, stats = model(o, d, frames, True, torch.Generator().manual_seed(99))
    return float(stats["distortion"].detach().mean()), first


def test_the_distortion_loss_is_added_with_its_weight_and_gathers_the_weights():
    spread_plain, _ = _trained_distortion(0.0)
    spread_regular, first = _trained_distortion(1.0)
    assert first > 0.0
    # the same start, the same rays: the weighted loss gathers each ray's weights into one
    # bin (of 32 on the ray's axis: one bin's own spread is (1/32) / 3), the plain one not
    assert spread_regular < 0.7 * spread_plain
    assert spread_regular == pytest.approx(1 / 96, rel=1e-3)
    model = build_model(TINY, SamplerConfig(), BOX, 3, distortion_weight=0.1)
    o, d, frames = _rays(8)
    pred, stats = model(o, d, frames, True, torch.Generator())
    with pytest.raises(ValueError, match="render statistics have no 'distortion'"):
        model.loss(pred, torch.zeros_like(pred))
    with torch.no_grad():  # rendering computes no distortion
        assert "distortion" not in model(o, d, frames)[1]


def test_plane_total_variation_needs_planes_and_is_added_with_its_weight():
    with pytest.raises(ValueError, match=r"train\.plane_tv_weight: 0\.1 needs model\.encoding"):
        config_from_dict({"train": {"plane_tv_weight": 0.1}})
    config_from_dict({"model": {"encoding": "planes"}, "train": {"plane_tv_weight": 0.1}})
    with pytest.raises(ValueError, match="plane_tv_weight: 0.1 needs a plane encoding"):
        build_model(TINY, SamplerConfig(), BOX, 3, plane_tv_weight=0.1)
    planes = TINY.model_copy(update={"encoding": "planes", "plane_resolutions": [4, 8]})
    model = build_model(planes, SamplerConfig(), BOX, 3, plane_tv_weight=0.5)
    o, d, frames = _rays(8)
    pred, stats = model(o, d, frames, True, torch.Generator())
    target = torch.zeros_like(pred)
    tv = model.field.pos_encoding.total_variation()
    assert float(tv.detach()) > 0
    torch.testing.assert_close(
        model.loss(pred, target, stats=stats), (pred**2).mean() + 0.5 * tv, rtol=1e-6, atol=0
    )
