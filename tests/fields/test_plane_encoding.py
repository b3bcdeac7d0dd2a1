"""The factorized-plane encoding (K-Planes' space planes) and its learning-rate group.

Bilinear interpolation reproduces any function that is bilinear in the plane's two
coordinates exactly, so planes holding a + b·u + c·v + e·u·v on their nodes give, at every
point, the product of the three analytic values: an oracle independent of grid_sample.
"""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.fields.encodings import PlaneEncoding
from nesp_s2l2.model.pipeline import build_model
from nesp_s2l2.train.config import ModelConfig, SamplerConfig

PAIRS = ((0, 1), (0, 2), (1, 2))  # the planes xy, xz, yz


def _bilinear_planes(enc: PlaneEncoding, coeffs: torch.Tensor) -> None:
    """Set every level's plane p, feature c to coeffs[p, c] · (1, u, v, u·v) on its nodes."""
    with torch.no_grad():
        for plane in enc.planes:
            r = plane.shape[-1]
            nodes = torch.linspace(-1.0, 1.0, r)
            v, u = torch.meshgrid(nodes, nodes, indexing="ij")  # rows: second coordinate
            basis = torch.stack((torch.ones_like(u), u, v, u * v))  # (4, r, r)
            plane.copy_(torch.einsum("pck,kij->pcij", coeffs, basis))


def _analytic(x: torch.Tensor, coeffs: torch.Tensor) -> torch.Tensor:
    """(N, 3) points → (N, C) product over the three planes of the bilinear functions."""
    out = torch.ones(x.shape[0], coeffs.shape[1], dtype=x.dtype)
    for p, (a, b) in enumerate(PAIRS):
        u, v = x[:, a : a + 1], x[:, b : b + 1]
        k = coeffs[p].to(x.dtype)  # (C, 4)
        out = out * (k[:, 0] + k[:, 1] * u + k[:, 2] * v + k[:, 3] * u * v)
    return out


@pytest.mark.parametrize("resolutions", [(2, 5), (3, 8, 17)])
def test_planes_interpolate_bilinear_functions_exactly(resolutions):
    g = torch.Generator().manual_seed(0)
    enc = PlaneEncoding(resolutions, features=3)
    coeffs = torch.randn(3, 3, 4, generator=g)
    _bilinear_planes(enc, coeffs)
    x = torch.rand(500, 3, generator=g) * 2 - 1
    out = enc(x)
    assert out.shape == (500, enc.out_dim) and enc.out_dim == 3 + 3 * len(resolutions)
    torch.testing.assert_close(out[:, :3], x)  # the point itself first
    want = _analytic(x, coeffs)
    for level in range(len(resolutions)):  # every level holds the same function here
        got = out[:, 3 + 3 * level : 6 + 3 * level]
        torch.testing.assert_close(got, want, atol=2e-5, rtol=1e-5)


def test_a_point_on_a_node_reads_that_node_and_each_plane_its_own_pair():
    enc = PlaneEncoding([5], features=1, init_range=(1.0, 1.0))
    with torch.no_grad():
        plane = enc.planes[0]
        # node (i, j) of plane p: column i along the pair's first coordinate, row j its second
        plane[0, 0, 3, 1] = 2.0  # xy plane at x = -0.5, y = 0.5
        plane[1, 0, 0, 1] = 3.0  # xz plane at x = -0.5, z = -1
        plane[2, 0, 4, 2] = 5.0  # yz plane at y = 0, z = 1
    x = torch.tensor(
        [[-0.5, 0.5, 0.3], [-0.5, 0.1, -1.0], [0.7, 0.0, 1.0], [-0.5, 0.5, -1.0], [0.9, -0.9, 0.1]]
    )
    # a neighbourhood of a raised node is interpolated: test nodes only where exact
    torch.testing.assert_close(enc(x[[3]])[:, 3], torch.tensor([6.0]))
    on_node = torch.tensor([[-0.5, 0.5, 0.5], [-0.5, -1.0, -1.0], [0.0, 0.0, 1.0]])
    torch.testing.assert_close(enc(on_node)[:, 3], torch.tensor([2.0, 3.0, 5.0]))
    torch.testing.assert_close(enc(x[[4]])[:, 3], torch.tensor([1.0]))  # far from them all


def test_outside_the_cube_the_border_is_read_and_gradients_reach_every_level():
    enc = PlaneEncoding([4, 8], features=2)
    x = torch.tensor([[0.3, -0.2, 0.9], [1.0, 1.0, 1.0]])
    outside = torch.tensor([[0.3, -0.2, 0.9], [3.0, 2.0, 1.5]])
    torch.testing.assert_close(enc(outside)[:, 3:], enc(x)[:, 3:])
    enc(torch.rand(64, 3) * 2 - 1).sum().backward()
    assert all(p.grad is not None and float(p.grad.abs().sum()) > 0 for p in enc.planes)
    with pytest.raises(ValueError, match=r"resolutions: need one or more, each >= 2, got \[1\]"):
        PlaneEncoding([1])
    with pytest.raises(ValueError, match=r"x: expected \(\.\.\., 3\)"):
        enc(torch.zeros(4, 2))


def test_the_planes_get_their_own_learning_rate_group():
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    model = build_model(
        ModelConfig(encoding="planes", plane_resolutions=[4, 8], plane_lr_scale=3.0),
        SamplerConfig(),
        box,
        3,
    )
    groups = model.optimizer_groups()
    planes = {id(p) for p in model.field.pos_encoding.parameters()}
    assert [g["lr_scale"] for g in groups] == [1.0, 3.0]
    assert {id(p) for p in groups[1]["params"]} == planes
    every = [id(p) for g in groups for p in g["params"]]
    assert sorted(every) == sorted(id(p) for p in model.parameters())  # each once
    plain = build_model(ModelConfig(), SamplerConfig(), box, 3).optimizer_groups()
    assert len(plain) == 1 and plain[0]["lr_scale"] == 1.0


def test_total_variation_of_planar_features_is_their_squared_slope_per_node():
    """Planes holding a + b·u + c·v on nodes h = 2 / (r − 1) apart change by b·h from node to
    node along u and by c·h along v: the total variation is the mean over the levels, planes
    and features of (b² + c²)·h², 0 for constant planes, and training on it alone flattens
    the planes."""
    enc = PlaneEncoding((3, 9), features=2)
    coeffs = torch.randn(3, 2, 4, generator=torch.Generator().manual_seed(2))
    coeffs[..., 3] = 0.0  # no u·v term: the slopes are the same on every row
    _bilinear_planes(enc, coeffs)
    slopes = (coeffs[..., 1] ** 2 + coeffs[..., 2] ** 2).mean()
    expect = slopes * ((2 / 2) ** 2 + (2 / 8) ** 2) / 2
    torch.testing.assert_close(enc.total_variation(), expect)
    coeffs[..., 1:] = 0.0
    _bilinear_planes(enc, coeffs)
    assert float(enc.total_variation().detach()) == 0.0
    rough = PlaneEncoding((8,), features=3)
    before = float(rough.total_variation().detach())
    opt = torch.optim.Adam(rough.parameters(), lr=0.02)
    for _ in range(50):
        opt.zero_grad()
        rough.total_variation().backward()
        opt.step()
    assert float(rough.total_variation().detach()) < before / 10
