"""Unbounded scenes: the scene contraction, the whole-ray sampler and the contracted grid.

The contraction (mip-NeRF 360's, with the L∞ or the L2 norm) must be the identity in the
box, continuous across its faces, monotone along rays, onto the cube [−2, 2]³ (the ball of
radius 2), finite with a finite Jacobian far away, and inverted by ``uncontract``. The
sampler must tile each ray from its origin to t_far with its bins (δ in world units),
linearly in distance inside the box and linearly in disparity outside; the grid over the
contracted cube must look up the cells it estimates, far points included.
"""

from __future__ import annotations

import math

import pytest
import torch

from nesp_s2l2.render.samplers import (
    OccupancyGrid,
    contract,
    field_coordinates,
    sample_rays,
    sample_rays_unbounded,
    uncontract,
)
from nesp_s2l2.render.volume import render_weights

UNIT = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
NORMS = {"inf": math.inf, "l2": 2}


def _norm(x: torch.Tensor, order: str) -> torch.Tensor:
    return torch.linalg.vector_norm(x, ord=NORMS[order], dim=-1)


def test_contraction_is_the_identity_inside_the_box():
    g = torch.Generator().manual_seed(0)
    x = torch.rand(5000, 3, generator=g, dtype=torch.float64) * 2 - 1  # the box, L∞ ≤ 1
    faces = torch.cat((torch.eye(3), -torch.eye(3))).double()
    x = torch.cat((x, faces, faces * 0.5 + 0.5 * torch.sign(faces).sum(-1, keepdim=True)))
    assert torch.equal(contract(x, "inf"), x)
    ball = x[_norm(x, "l2") <= 1]  # the L2 contraction: the identity on the unit ball
    assert len(ball) > 1000 and torch.equal(contract(ball, "l2"), ball)
    corner = torch.tensor([[0.9, 0.9, 0.9]], dtype=torch.float64)  # in the box, not the ball
    assert not torch.allclose(contract(corner, "l2"), corner)


@pytest.mark.parametrize("order", ["inf", "l2"])
def test_contraction_is_continuous_across_the_boundary(order):
    g = torch.Generator().manual_seed(1)
    x = torch.randn(2000, 3, generator=g, dtype=torch.float64)
    on = x / _norm(x, order)[:, None]  # on the boundary ‖x‖ = 1
    for eps in (1e-3, 1e-6):
        inside, outside = contract(on * (1 - eps), order), contract(on * (1 + eps), order)
        # Lipschitz with constant ≤ 2 (the tangential stretch 2 − 1/‖x‖ ÷ ‖x‖ near 1)
        assert float((outside - inside).norm(dim=-1).max()) < 3 * eps * 2


@pytest.mark.parametrize("order", ["inf", "l2"])
def test_contraction_is_monotone_along_random_rays(order):
    """Along any ray the contracted norm 2 − 1/‖x‖ orders the points as ‖x‖ does; along a
    ray from the centre every coordinate moves away from 0 (no fold back), and the image
    points of increasing distance are distinct."""
    g = torch.Generator().manual_seed(2)
    n, s = 300, 400
    o = torch.randn(n, 3, generator=g, dtype=torch.float64) * 3
    d = torch.nn.functional.normalize(torch.randn(n, 3, generator=g, dtype=torch.float64), dim=-1)
    t = torch.logspace(-3, 4, s, dtype=torch.float64)
    x = o[:, None] + t[None, :, None] * d[:, None]
    y = contract(x, order)
    rho, rho_c = _norm(x, order), _norm(y, order)
    order_x = torch.argsort(rho.reshape(-1))
    assert bool((torch.diff(rho_c.reshape(-1)[order_x]) >= -1e-12).all())
    # Beyond its closest approach (in the norm) every ray's image moves outward for good
    after = torch.arange(s)[None, :] > rho.argmin(-1)[:, None]
    steps = torch.diff(rho_c, dim=-1)
    assert bool((steps[after[:, 1:]] >= -1e-12).all())
    radial = contract(t[None, :, None] * d[:, None], order)  # rays from the centre
    assert bool((torch.diff(radial.abs(), dim=1) >= -1e-12).all())
    assert bool((torch.diff(_norm(radial, order), dim=1) > 0).all())


@pytest.mark.parametrize("order", ["inf", "l2"])
def test_contraction_maps_everything_into_the_cube_and_inverts(order):
    g = torch.Generator().manual_seed(3)
    for dtype in (torch.float32, torch.float64):
        scale = torch.logspace(0, 37, 64, dtype=dtype)  # up to 1e37, near float32's largest
        x = torch.randn(64, 50, 3, generator=g, dtype=dtype) * scale[:, None, None]
        y = contract(x, order)
        assert bool(torch.isfinite(y).all())
        assert float(y.abs().max()) <= 2.0 and float(_norm(y, order).max()) <= 2.0 + 1e-6
        # large points keep their direction (the L2 norm does not overflow when squared)
        direction = x / x.abs().amax(-1, keepdim=True)  # scaled first: x·x overflows float32
        cos = torch.nn.functional.cosine_similarity(direction, y, dim=-1)
        assert float(cos.min()) > 1 - 1e-5
    x = torch.randn(4000, 3, generator=g, dtype=torch.float64) * 20
    torch.testing.assert_close(uncontract(contract(x, order), order), x, rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="contraction: expected 'inf' or 'l2', got 'none'"):
        contract(x, "none")


@pytest.mark.parametrize("order", ["inf", "l2"])
def test_contraction_jacobian_is_finite_and_orientation_preserving_far_away(order):
    """The Jacobian has no NaN from the box out to 1e12, its determinant is positive (locally
    invertible) and matches the closed form of the radial and tangential stretch."""
    g = torch.Generator().manual_seed(4)
    for r in (0.5, 1.5, 10.0, 1e4, 1e12):
        x = torch.randn(3, generator=g, dtype=torch.float64)
        x = x / _norm(x, order) * r
        jac = torch.autograd.functional.jacobian(lambda p: contract(p, order), x)
        assert bool(torch.isfinite(jac).all()), r
        det = float(torch.linalg.det(jac))
        if r <= 1:
            torch.testing.assert_close(jac, torch.eye(3, dtype=torch.float64))
        else:  # radial 1/ρ², twice tangential (2 − 1/ρ)/ρ
            expected = (1 / r**2) * ((2 - 1 / r) / r) ** 2
            assert det > 0 and det == pytest.approx(expected, rel=1e-6), r


def test_field_coordinates_are_the_contracted_box_coordinates_halved():
    box = torch.tensor([[0.0, -1.0, 2.0], [4.0, 1.0, 3.0]])
    p = torch.tensor([[2.0, 0.0, 2.5], [4.0, 1.0, 3.0], [2.0 + 2.0 * 3, 0.0, 2.5]])
    f = field_coordinates(p, box, "inf")
    torch.testing.assert_close(f[:2], 0.5 * torch.tensor([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]))
    torch.testing.assert_close(f[2], torch.tensor([0.5 * (2 - 1 / 3), 0.0, 0.0]))
    box_coordinates = (p - box[0]) * 2 / (box[1] - box[0]) - 1
    torch.testing.assert_close(field_coordinates(p, box, "none"), box_coordinates)


def _rays(n: int, seed: int):
    """Cameras 5–6 box half-sizes from the centre looking about at it (many rays through the
    box, some past it), some rays from inside the box, some pointing away."""
    g = torch.Generator().manual_seed(seed)
    o = torch.nn.functional.normalize(torch.randn(n, 3, generator=g), dim=-1)
    o = o * (5 + torch.rand(n, 1, generator=g))
    d = torch.nn.functional.normalize(-o + 1.5 * torch.randn(n, 3, generator=g), dim=-1)
    o[: n // 10] = torch.rand(n // 10, 3, generator=g) * 1.6 - 0.8  # inside the box
    d[n // 10 : n // 5] = torch.nn.functional.normalize(o[n // 10 : n // 5], dim=-1)  # away
    return o, d


@pytest.mark.parametrize("order", ["inf", "l2"])
def test_unbounded_samples_tile_each_ray_from_its_origin_to_far(order):
    o, d = _rays(400, 5)
    box = torch.tensor([[-1.0, -2.0, -1.0], [1.0, 2.0, 0.5]])  # not a cube: far = 1000 × 4
    for jitter in (True, False):
        s = sample_rays_unbounded(
            o, d, box, 32, 24, 1000.0, order, jitter=jitter, generator=torch.Generator()
        )
        assert s.contraction == order and bool(torch.isfinite(s.normalized).all())
        assert float(s.normalized.abs().max()) <= 1.0  # the field's inputs: contracted ÷ 2
        assert bool((s.deltas > 0).all())
        counts = torch.bincount(s.ray_indices, minlength=400)
        assert int(counts.min()) >= 11 and int(counts.max()) <= 32 + 24  # every ray sampled
        total = torch.zeros(400, dtype=torch.float64).index_add_(
            0, s.ray_indices, s.deltas.double()
        )
        torch.testing.assert_close(total, torch.full((400,), 4000.0, dtype=torch.float64))
        # The samples are ordered along their ray, at distances inside their bins
        t = ((s.positions - o[s.ray_indices]) * d[s.ray_indices]).sum(-1)
        same = s.ray_indices[1:] == s.ray_indices[:-1]
        assert bool((t[1:][same] > t[:-1][same]).all())
        off_ray = (s.positions - o[s.ray_indices] - t[:, None] * d[s.ray_indices]).norm(dim=-1)
        assert float((off_ray / (1 + t)).max()) < 1e-3  # on the ray (float32 far away)
        assert float(t.min()) >= 0.0 and float(t.max()) < 4000.0


@pytest.mark.parametrize("half", [1.0, 2.5])
def test_unbounded_bins_are_linear_in_the_box_and_in_disparity_outside(half):
    """A ray along −x from x = 5 box half-sizes through a box of half-size ``half`` along x
    (1 across), 32 + 32 bins (a = b = 16 bins per contracted unit). In box units (world ÷
    ``half``): 12.8 bins in front of the box (δ/(1 + δ) = 4/5 of b), 32 across it (1/16
    each: the bounded sampler's step), b·(1 − 1/(1 + δ)) behind it; the full bins outside
    are evenly spaced in the disparity 1/(1 + δ) from the box face."""
    box = torch.tensor([[-half, -1.0, -1.0], [half, 1.0, 1.0]], dtype=torch.float64)
    o = torch.tensor([[5.0 * half, 0.1, 0.2]], dtype=torch.float64)
    d = torch.tensor([[-1.0, 0.0, 0.0]], dtype=torch.float64)
    s = sample_rays_unbounded(o, d, box, 32, 32, 1e4, "inf", jitter=False)
    t = (5.0 * half - s.positions[:, 0]) / half  # box units
    total = 2e4 * max(half, 1.0) / half  # t_far = far × the longest side
    assert len(s) == math.ceil(12.8 + 32 + 16 * (total - 6) / (total - 5))
    assert float(s.deltas.sum()) == pytest.approx(total * half, rel=1e-12)
    assert int(((t > 4.0) & (t < 6.0)).sum()) == 32
    inside = (t > 4.0 + 1 / 16) & (t < 6.0 - 1 / 16)
    assert int(inside.sum()) == 30
    torch.testing.assert_close(s.deltas[inside] / half, torch.full((30,), 1 / 16).double())
    behind = torch.nonzero(t > 6.0 + 1 / 32).squeeze(1)[:-1]  # the last bin is cut at t_far
    front = t < 4.0 - 1 / 32
    for w in (1.0 / (1.0 + (t[behind] - 6.0)), 1.0 / (1.0 + (4.0 - t[front]))):
        steps = torch.diff(w)
        assert len(steps) >= 10
        torch.testing.assert_close(
            steps, torch.full_like(steps, float(steps[0])), rtol=1e-9, atol=0
        )
        assert abs(float(steps[0])) == pytest.approx(1 / 16, rel=1e-9)
    o, d = o.float(), d.float()
    with pytest.raises(ValueError, match="outer_samples: must be positive, got 0"):
        sample_rays_unbounded(o, d, UNIT, 32, 0, 1e4)
    with pytest.raises(ValueError, match="far: must be a positive finite"):
        sample_rays_unbounded(o, d, UNIT, 32, 8, math.inf)


def test_a_sphere_far_outside_the_box_is_rendered_at_its_distance():
    """An opaque ball of radius 1.5 centred 8 box half-sizes away: with the contraction the
    rays that meet it stop at its surface (expected depth within a bin or two of the true
    distance, opacity ≈ 1) and the others pass; the bounded sampler never reaches it."""
    centre, radius = torch.tensor([8.0, 0.0, 0.0]), 1.5
    g = torch.Generator().manual_seed(6)
    n = 200
    o = torch.zeros(n, 3)
    target = centre + torch.randn(n, 3, generator=g) * torch.tensor([0.0, 1.5, 1.5])
    d = torch.nn.functional.normalize(target - o, dim=-1)
    s = sample_rays_unbounded(o, d, UNIT, 64, 512, 1000.0, "inf", jitter=False)
    p = s.positions
    sigma = 200.0 * ((p - centre).norm(dim=-1) < radius).double()
    w, trans = render_weights(sigma, s.deltas.double(), s.ray_indices, n)
    t = ((p - o[s.ray_indices]) * d[s.ray_indices]).sum(-1).double()
    depth = torch.zeros(n, dtype=torch.float64).index_add_(0, s.ray_indices, w * t)
    b = (d * (o - centre)).sum(-1)  # the exact first hit of each ray with the sphere
    disc = b**2 - ((o - centre) ** 2).sum(-1) + radius**2
    hits, misses = disc > 0.5, disc < -0.5
    first = -b - disc.clamp_min(0).sqrt()
    assert int(hits.sum()) > 50 and int(misses.sum()) > 20
    assert float(trans[hits].max()) < 1e-3 and float(trans[misses].min()) > 0.999
    bin_length = float(s.deltas[(t - 7.5).abs() < 1.5].max())  # the world bins out there
    assert bin_length < 0.35
    assert float((depth[hits] / (1 - trans[hits]) - first[hits]).abs().max()) < 1.5 * bin_length
    bounded = sample_rays(o, d, UNIT, 64, jitter=False)
    assert float(bounded.positions.norm(dim=-1).max()) <= math.sqrt(3) + 1e-5


@pytest.mark.parametrize("order", ["inf", "l2"])
def test_contracted_grid_looks_up_the_cells_it_estimates(order):
    """The grid over the contracted cube: a ball far outside the box is estimated into the
    cells its points fall in (world lookups of the ball's points are occupied, far from it
    empty); ``occupied_along`` equals the lookup of the points; the unbounded sampler keeps
    the samples in the ball and drops the empty space."""
    centre, radius = torch.tensor([0.0, 4.0, 0.0]), 2.0
    grid = OccupancyGrid(UNIT, 32, threshold=0.01, contraction=order, outer_step_scale=1.0)
    if order == "l2":  # the corners outside the ball of radius 2 are never sampled: empty
        assert 0.5 < grid.occupied_fraction < 0.9
    else:
        assert grid.occupied_fraction == 1.0

    def ball(f):  # the field's inputs → world (the unit box: world = box coordinates)
        return 100.0 * ((uncontract(2.0 * f, order) - centre).norm(dim=-1) < radius).float()

    for seed in range(12):  # cells far out are large: a few random points to find the ball
        grid.update(ball, step_size=2.0 / 64, generator=torch.Generator().manual_seed(seed))
    g = torch.Generator().manual_seed(7)
    unit = torch.nn.functional.normalize(torch.randn(500, 3, generator=g), dim=-1)
    assert bool(grid.occupied_at(centre + radius * 0.6 * unit).all())
    far_away = torch.tensor([[0.0, -4.0, 0.0], [4.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0, 0, -30.0]])
    assert not bool(grid.occupied_at(far_away).any())
    assert 0.0 < grid.occupied_fraction < 0.05
    # occupied_along on a contracted grid: the lookup of the points themselves
    o = torch.randn(50, 3, generator=g) * 3
    dirs = torch.nn.functional.normalize(torch.randn(50, 3, generator=g), dim=-1)
    t_first, step = torch.rand(50, generator=g), 0.1 + torch.rand(50, generator=g)
    along = grid.occupied_along(o, dirs, t_first, step, 30)
    t = t_first[:, None] + torch.arange(30) * step[:, None]
    assert torch.equal(along, grid.occupied_at(o[:, None] + t[..., None] * dirs[:, None]))
    # The sampler drops the empty cells only: ray 0 keeps every sample in the ball and
    # none near the box, ray 1 (the other way) keeps nothing.
    rays_o = torch.zeros(2, 3)
    rays_d = torch.tensor([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
    full = sample_rays_unbounded(rays_o, rays_d, UNIT, 64, 128, 1000.0, order, jitter=False)
    s = sample_rays_unbounded(rays_o, rays_d, UNIT, 64, 128, 1000.0, order, grid, jitter=False)
    assert set(s.ray_indices.tolist()) == {0} and 0 < len(s) < len(full) / 4
    in_ball = full.positions[((full.positions - centre).norm(dim=-1) < radius)]
    assert len(in_ball) > 5
    kept = s.positions[:, 1]
    assert float(kept.min()) > 1.55 and bool(torch.isin(in_ball[:, 1], kept).all())
    with pytest.raises(ValueError, match="grid: its contraction 'none' is not the sampler's"):
        sample_rays_unbounded(rays_o, rays_d, UNIT, 8, 8, 10.0, order, OccupancyGrid(UNIT, 4))


def test_contracted_grid_cell_steps_are_the_world_bin_lengths():
    """Inside the box a cell's step is the sampler's; outside, the world length of a bin,
    outer_step_scale × ρ² with ρ the world norm of the cell centre: a faint density far away
    is opaque over a long bin and stays occupied, the same density inside the box does not."""
    grid = OccupancyGrid(UNIT, 16, threshold=0.01, contraction="inf", outer_step_scale=2.0)
    centres = torch.tensor([[0.03, 0.03, 0.03], [0.97, 0.03, 0.03]])  # field inputs
    cells = grid.field_cell_index(centres)
    scale = grid.step_scale[cells]
    rho_c = 2 * (15.5 / 16 * 2 - 1)  # contracted norm of the outer cell's centre
    assert float(scale[0]) == 1.0
    assert float(scale[1]) == pytest.approx(2.0 / (2.0 - rho_c) ** 2, rel=1e-6)
    grid.update(lambda f: torch.full(f.shape[:1], 0.05), step_size=0.05)
    assert not bool(grid.occupied[cells[0]]) and bool(grid.occupied[cells[1]])


def test_near_drops_exactly_the_samples_closer_than_it_and_nothing_else():
    o, d = _rays(300, 11)
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    full = sample_rays_unbounded(o, d, box, 32, 32, 1e3, "inf", jitter=False)
    cut = sample_rays_unbounded(o, d, box, 32, 32, 1e3, "inf", jitter=False, near=1.5)
    t_full = ((full.positions - o[full.ray_indices]) * d[full.ray_indices]).sum(-1)
    keep = t_full >= 1.5
    assert 0 < int((~keep).sum()) < len(full)  # some, not all, samples were that close
    torch.testing.assert_close(cut.normalized, full.normalized[keep])
    torch.testing.assert_close(cut.deltas, full.deltas[keep])
    assert torch.equal(cut.ray_indices, full.ray_indices[keep])
    with pytest.raises(ValueError, match="near: must be a finite distance >= 0"):
        sample_rays_unbounded(o, d, box, 32, 32, 1e3, "inf", near=-1.0)


def test_unbounded_spans_are_the_bins_on_the_rays_s_axis():
    """Each sample's span is its bin of S (the sampler's coordinate) from the ray's origin,
    ÷ the K bins per ray. On a ray along −x from x = 5 through the unit box with 32 + 32
    bins (a = b = 16), S(t) = −16·δ/(1 + δ) in front of the box (δ = 4 − t), 16·(t − 4)
    across it and 32 + 16·δ/(1 + δ) behind it (δ = t − 6), and S(0) = −12.8: the rendering
    samples (no jitter) sit at their spans' midpoints m = (S(t) + 12.8) / 64."""
    o = torch.tensor([[5.0, 0.1, 0.2]], dtype=torch.float64)
    d = torch.tensor([[-1.0, 0.0, 0.0]], dtype=torch.float64)
    s = sample_rays_unbounded(o, d, UNIT.double(), 32, 32, 1e4, "inf", jitter=False, spans=True)
    t = 5.0 - s.positions[:, 0]
    front, behind = (4.0 - t).clamp_min(0.0), (t - 6.0).clamp_min(0.0)
    big_s = torch.where(
        t < 4.0,
        -16.0 * front / (1.0 + front),
        torch.where(t > 6.0, 32.0 + 16.0 * behind / (1.0 + behind), 16.0 * (t - 4.0)),
    )
    torch.testing.assert_close(s.spans.mean(-1), (big_s + 12.8) / 64.0, rtol=0, atol=1e-9)
    # on random rays, with jitter: the spans tile each ray's axis from 0 in bins of 1/K (the
    # last one cut at far), in order; a near plane and a grid keep the kept samples' spans
    o, d = _rays(300, 7)
    for order in ("inf", "l2"):
        full = sample_rays_unbounded(
            o, d, UNIT, 24, 40, 1e3, order, generator=torch.Generator(), spans=True
        )
        first = torch.ones(len(full), dtype=torch.bool)
        first[1:] = full.ray_indices[1:] != full.ray_indices[:-1]
        assert bool((full.spans[first, 0] == 0).all())
        torch.testing.assert_close(full.spans[1:, 0][~first[1:]], full.spans[:-1, 1][~first[1:]])
        lengths = full.spans[:, 1] - full.spans[:, 0]
        last = torch.ones_like(first)
        last[:-1] = first[1:]
        torch.testing.assert_close(lengths[~last], torch.full_like(lengths[~last], 1 / 64))
        assert bool((lengths[last] > 0).all() and (lengths[last] <= 1 / 64 + 1e-6).all())
    full = sample_rays_unbounded(o, d, UNIT, 32, 32, 1e3, "inf", jitter=False, spans=True)
    assert sample_rays_unbounded(o, d, UNIT, 32, 32, 1e3, "inf", jitter=False).spans is None
    cut = sample_rays_unbounded(o, d, UNIT, 32, 32, 1e3, "inf", jitter=False, near=1.5, spans=True)
    t_full = ((full.positions - o[full.ray_indices]) * d[full.ray_indices]).sum(-1)
    torch.testing.assert_close(cut.spans, full.spans[t_full >= 1.5])
    grid = OccupancyGrid(UNIT, 8, contraction="inf")
    inside = full.normalized.abs().amax(-1) < 0.5  # the box: contracted ÷ 2 within 1/2
    grid.occupied.zero_()
    grid.occupied[grid.field_cell_index(full.normalized[inside])] = True
    kept = sample_rays_unbounded(o, d, UNIT, 32, 32, 1e3, "inf", grid, jitter=False, spans=True)
    occupied = grid.occupied_at_field(full.normalized)
    assert 0 < len(kept) == int(occupied.sum()) < len(full)
    torch.testing.assert_close(kept.spans, full.spans[occupied])
