"""Volume rendering: weights and transmittance against hand-computed values and a dense
reference; ray/box intersection; stratified + occupancy-grid sampling; the distortion loss
against its integral definition."""

from __future__ import annotations

import math

import pytest
import torch

from nesp_s2l2.render import (
    OccupancyGrid,
    accumulate,
    distortion,
    ray_aabb,
    render_weights,
    render_weights_dense,
    sample_rays,
    transmittance_before,
)


def test_weights_match_hand_computed_values():
    # Ray 0: σ = (1, 4, 0.5), δ = (0.5, 0.25, 0.8) → τ = (0.5, 1.0, 0.4), all different, so
    # a sample given its neighbour's depth (an off-by-one) or its own depth in its
    # transmittance (inclusive instead of exclusive) shows. Ray 1: no samples. Ray 2: one
    # sample, σδ = 3. Ray 3: τ = (0.2, 0.3), right after ray 2 (segment boundaries).
    sigmas = torch.tensor([1.0, 4.0, 0.5, 6.0, 2.0, 1.0], dtype=torch.float64)
    deltas = torch.tensor([0.5, 0.25, 0.8, 0.5, 0.1, 0.3], dtype=torch.float64)
    rays = torch.tensor([0, 0, 0, 2, 3, 3])
    w, t = render_weights(sigmas, deltas, rays, 4)
    e = math.exp
    expected = [
        1 - e(-0.5),
        e(-0.5) * (1 - e(-1.0)),
        e(-1.5) * (1 - e(-0.4)),
        1 - e(-3.0),
        1 - e(-0.2),
        e(-0.2) * (1 - e(-0.3)),
    ]
    assert w.tolist() == pytest.approx(expected, abs=1e-12)
    assert t.tolist() == pytest.approx([e(-1.9), 1.0, e(-3.0), e(-0.5)], abs=1e-12)
    # Σ w + T = 1 per ray (energy bookkeeping of emission-absorption).
    total = torch.zeros(4, dtype=torch.float64).index_add_(0, rays, w) + t
    assert total.tolist() == pytest.approx([1.0, 1.0, 1.0, 1.0], abs=1e-12)
    # The dense layout (ray 1 and the missing samples as σ = 0) gives the same numbers.
    dense_s = torch.tensor([[1.0, 4.0, 0.5], [0, 0, 0], [6.0, 0, 0], [2.0, 1.0, 0]])
    dense_d = torch.tensor([[0.5, 0.25, 0.8], [1, 1, 1], [0.5, 1, 1], [0.1, 0.3, 1]])
    w_dense, t_dense = render_weights_dense(dense_s.double(), dense_d.double())
    assert w_dense[[0, 0, 0, 2, 3, 3], [0, 1, 2, 0, 0, 1]].tolist() == pytest.approx(expected)
    assert t_dense.tolist() == pytest.approx(t.tolist())


def test_packed_equals_dense_on_random_rays():
    g = torch.Generator().manual_seed(0)
    n, s = 50, 40
    sig = torch.rand(n, s, generator=g, dtype=torch.float64) * 5
    dl = torch.rand(n, s, generator=g, dtype=torch.float64) * 0.1
    keep = torch.rand(n, s, generator=g) < 0.6
    keep[3] = False  # a ray with no samples
    dense_sig = torch.where(keep, sig, torch.zeros_like(sig))
    w_dense, t_dense = render_weights_dense(dense_sig, dl)
    r, c = keep.nonzero(as_tuple=True)
    w, t = render_weights(sig[r, c], dl[r, c], r, n)
    torch.testing.assert_close(w, w_dense[r, c])
    torch.testing.assert_close(t, t_dense)
    assert t[3] == 1.0
    values = torch.randn(len(r), 5, generator=g, dtype=torch.float64)
    dense_vals = torch.zeros(n, s, 5, dtype=torch.float64)
    dense_vals[r, c] = values
    torch.testing.assert_close(
        accumulate(values, w, r, n), (w_dense[..., None] * dense_vals).sum(1)
    )


def test_float32_packed_weights_keep_precision_over_long_batches():
    # 20 000 opaque-ish rays: a float32 cumulative sum over the whole batch would lose the
    # per-ray optical depth; the float64 segmented sum must not.
    g = torch.Generator().manual_seed(1)
    n, s = 20000, 8
    sig = torch.rand(n, s, generator=g) * 50
    dl = torch.full((n, s), 0.05)
    r = torch.arange(n).repeat_interleave(s)
    w, t = render_weights(sig.flatten(), dl.flatten(), r, n)
    w_ref, t_ref = render_weights_dense(sig.double(), dl.double())
    assert float((w.double() - w_ref.flatten()).abs().max()) < 1e-5
    assert float((t.double() - t_ref).abs().max()) < 1e-5


def test_ray_aabb_hits_and_misses():
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    o = torch.tensor([[-3.0, 0.0, 0.0], [-3.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    near, far, hit = ray_aabb(o, d, box)
    assert hit.tolist() == [True, False, True]
    assert near[0] == pytest.approx(2.0) and far[0] == pytest.approx(4.0)
    assert near[2] == pytest.approx(0.0) and far[2] == pytest.approx(1.0)  # origin inside


def test_stratified_samples_cover_the_chord_inside_the_box():
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    o = torch.tensor([[-3.0, 0.2, 0.1], [-3.0, 2.0, 0.0]])
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    s = sample_rays(o, d, box, 16, jitter=True, generator=torch.Generator().manual_seed(0))
    assert s.ray_indices.tolist() == [0] * 16  # the missing ray has no samples
    assert bool((s.positions[:, 0] > -1).all() and (s.positions[:, 0] < 1).all())
    assert float(s.deltas.sum()) == pytest.approx(2.0)  # bins tile the chord
    assert bool((s.normalized.abs() <= 1).all())
    # One sample per bin: sorted along the ray, one in each of the 16 bins.
    bins = ((s.positions[:, 0] + 1) / 2 * 16).floor()
    assert bins.tolist() == [float(i) for i in range(16)]
    # Jittered as nerfacc's stratified marching: one uniform offset per ray shifts all its
    # bins alike (evenly spaced samples), a new draw per ray and generator state; rendering
    # (no jitter) takes the bin centres.
    offsets = (s.positions[:, 0] + 1) / 2 * 16 - bins  # position within its bin, in [0, 1)
    assert float(offsets.max() - offsets.min()) < 1e-4
    centres = sample_rays(o, d, box, 16, jitter=False)
    assert torch.allclose(((centres.positions[:, 0] + 1) / 2 * 16) % 1, torch.tensor(0.5))
    again = sample_rays(o, d, box, 16, jitter=True, generator=torch.Generator().manual_seed(1))
    assert not torch.allclose(again.positions, s.positions)
    many = torch.tensor([[-3.0, 0.0, 0.0]]).expand(4000, 3)
    m = sample_rays(many, d[:1].expand(4000, 3), box, 16, generator=torch.Generator())
    per_ray = ((m.positions[:, 0] + 1) / 2 * 16 % 1).reshape(4000, 16)
    assert float((per_ray - per_ray[:, :1]).abs().max()) < 1e-4
    first = per_ray[:, 0]  # uniform on [0, 1): mean 1/2, variance 1/12, every decile filled
    assert abs(float(first.mean()) - 0.5) < 0.02 and abs(float(first.var()) - 1 / 12) < 0.006
    assert torch.histc(first, 10, 0, 1).min() > 300


@pytest.mark.slow
def test_occupancy_grid_skips_empty_space_and_keeps_the_object():
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    grid = OccupancyGrid(box, resolution=16, threshold=0.01)
    assert grid.occupied_fraction == 1.0  # optimistic start

    def ball(x):  # normalized coordinates == world here; dense ball of radius 0.3
        return 100.0 * (x.norm(dim=-1) < 0.3).float()

    for _ in range(4):  # random points per cell: a few updates find every cell of the ball
        grid.update(ball, step_size=2.0 / 64, generator=torch.Generator().manual_seed(_))
    assert 0.0 < grid.occupied_fraction < 0.05
    o = torch.tensor([[-3.0, 0.0, 0.0], [-3.0, 0.8, 0.0]])
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    s = sample_rays(o, d, box, 64, grid=grid, jitter=False)
    assert set(s.ray_indices.tolist()) == {0}  # the ray that misses the ball is skipped
    assert bool((s.positions.norm(dim=-1) < 0.3 + 2 * math.sqrt(3) / 16).all())
    assert len(s) >= 0.3 * 2 / (2 / 64)  # every sample inside the ball is kept
    # Decay: when the object disappears the cells empty out again.
    for _ in range(200):
        grid.update(lambda x: torch.zeros(x.shape[0]), step_size=2.0 / 64)
    assert grid.occupied_fraction == 0.0
    state = grid.state_dict()
    other = OccupancyGrid(box, resolution=16)
    other.load_state_dict(state)
    assert other.occupied_fraction == 0.0


def test_transmittance_before_each_sample():
    sigmas = torch.tensor([1.0, 2.0, 0.0, 6.0, 3.0, 1.0], dtype=torch.float64)
    deltas = torch.tensor([0.5, 0.25, 1.0, 0.5, 0.1, 0.2], dtype=torch.float64)
    rays = torch.tensor([0, 0, 0, 2, 3, 3])
    t = transmittance_before(sigmas, deltas, rays, 4)
    e = math.exp
    assert t.tolist() == pytest.approx([1.0, e(-0.5), e(-1.0), 1.0, 1.0, e(-0.3)], abs=1e-12)


def test_occupancy_grid_marks_the_cells_of_an_off_centre_object():
    # A non-cubic box and a small ball off every symmetry axis: the cell the grid estimates
    # is the cell it later looks up (no transposed or mirrored axes between the two).
    box = torch.tensor([[0.0, -1.0, 2.0], [4.0, 1.0, 3.0]])
    grid = OccupancyGrid(box, resolution=10, threshold=0.01)
    centre = torch.tensor([0.5, -0.3, 0.1])  # normalized box coordinates

    def ball(x):
        return 100.0 * ((x - centre).norm(dim=-1) < 0.15).float()

    for seed in range(6):
        grid.update(ball, step_size=0.05, generator=torch.Generator().manual_seed(seed))

    def world(normalized):
        return box[0] + (torch.as_tensor(normalized) + 1) / 2 * (box[1] - box[0])

    assert bool(grid.occupied_at(world(centre)))
    for elsewhere in ([0.1, -0.3, 0.5], [-0.5, 0.3, -0.1], [0.5, 0.3, 0.1], [-0.3, 0.5, 0.1]):
        assert not bool(grid.occupied_at(world(elsewhere))), elsewhere
    # The occupied cells are about the ball's volume: 8 cells of (2/10)³ around a radius 0.15.
    assert 1 <= int(grid.occupied.sum()) <= 8


def test_occupancy_cell_index_is_the_floor_of_the_box_coordinates():
    """Flat cell index against an independent integer computation (floor, clamp, row-major),
    for points inside and outside the box and on cell faces."""
    from nesp_s2l2.render.samplers import OccupancyGrid

    aabb = torch.tensor([[-2.0, -1.0, 0.0], [3.0, 1.5, 2.0]])
    r = 16
    grid = OccupancyGrid(aabb, r)
    g = torch.Generator().manual_seed(0)
    size = aabb[1] - aabb[0]
    pts = torch.rand(5000, 3, generator=g) * 1.4 * size + aabb[0] - 0.2 * size
    faces = aabb[0] + size * torch.randint(0, r + 1, (500, 3), generator=g) / r
    pts = torch.cat((pts, faces)).double()
    ijk = torch.floor((pts - aabb[0].double()) / size.double() * r).long().clamp(0, r - 1)
    expected = ijk[:, 0] * r * r + ijk[:, 1] * r + ijk[:, 2]
    got = grid.cell_index(pts)
    assert torch.equal(got, expected)
    assert torch.equal(grid.cell_index(pts.reshape(11, 500, 3)), expected.reshape(11, 500))


def test_occupancy_along_rays_equals_the_lookup_of_the_points():
    """``occupied_along`` (cell coordinates affine in the bin index, per axis) against
    ``occupied_at`` of the world points o + (t_first + k·step)·d, on a random grid over an
    off-centre box, rays that start inside, outside and leave the box."""
    from nesp_s2l2.render.samplers import OccupancyGrid

    g = torch.Generator().manual_seed(2)
    aabb = torch.tensor([[-2.0, -1.0, 0.0], [3.0, 1.5, 2.0]])
    grid = OccupancyGrid(aabb, 12)
    grid.occupied.copy_(torch.rand(12**3, generator=g) < 0.3)
    n, s = 300, 40
    o = (
        aabb[0]
        + torch.rand(n, 3, generator=g) * 1.6 * (aabb[1] - aabb[0])
        - 0.3 * (aabb[1] - aabb[0])
    )
    d = torch.nn.functional.normalize(torch.randn(n, 3, generator=g), dim=-1)
    t_first = torch.rand(n, generator=g) * 0.5
    step = 0.02 + 0.2 * torch.rand(n, generator=g)
    t = t_first[:, None] + torch.arange(s) * step[:, None]
    points = o.double()[:, None, :] + t.double()[..., None] * d.double()[:, None, :]
    expected = grid.occupied[grid.cell_index(points)]
    got = grid.occupied_along(o, d, t_first, step, s)
    assert got.shape == (n, s)
    # float32 rounding may move a point that lies within 1e-5 of a cell face
    assert float((got != expected).float().mean()) < 2e-3
    assert 0.1 < float(got.float().mean()) < 0.5


def test_occupancy_grid_schedule_updates_at_warmup_plus_multiples_of_every():
    """nerfacc's update_every_n_steps: no estimate during the warm-up, then a refresh at steps
    warmup, warmup + every, ... (an off-by-one or a schedule counted from 0 updates at other
    steps)."""
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    grid = OccupancyGrid(box, resolution=4, warmup_steps=3, update_every=4)
    calls = []

    def density(x):
        calls.append(len(x))
        return torch.zeros(len(x))

    updated = [s for s in range(16) if grid.update_every_n_steps(s, density, 0.1)]
    assert updated == [3, 7, 11, 15] and len(calls) == 4
    assert [grid.warming_up(s) for s in (0, 2, 3)] == [True, True, False]
    assert grid.occupied_fraction == 0.0  # the zero density was estimated everywhere
    with pytest.raises(ValueError, match="update_every: must be positive, got 0"):
        OccupancyGrid(box, update_every=0)


def _distortion_by_definition(w: torch.Tensor, spans: torch.Tensor) -> float:
    """mip-NeRF 360's eq. 15 for one ray's step-function weights, by its integral: the
    weights spread evenly over their bins (density w_i / l_i on [b_i, e_i]), ∫∫ |u − v| of
    that density with itself, by the midpoint rule on 1000 cells per bin (an oracle that
    knows nothing of the closed form; its error is 1e-6 of each bin's own part)."""
    cells = 1000
    points, masses = [], []
    for wi, (b, e) in zip(w.tolist(), spans.tolist(), strict=True):
        edges = torch.linspace(b, e, cells + 1, dtype=torch.float64)
        points.append(0.5 * (edges[1:] + edges[:-1]))
        masses.append(torch.full((cells,), wi / cells, dtype=torch.float64))
    u, m = torch.cat(points), torch.cat(masses)
    return float((m[:, None] * m[None, :] * (u[:, None] - u[None, :]).abs()).sum())


def test_distortion_is_the_double_integral_of_the_weights_spread():
    gen = torch.Generator().manual_seed(3)
    counts = [3, 0, 5, 1]  # ray 1 has no samples
    ray_indices = torch.repeat_interleave(torch.arange(4), torch.tensor(counts))
    w = torch.rand(sum(counts), generator=gen, dtype=torch.float64) * 0.5
    spans = []
    for c in counts:  # non-overlapping bins with gaps between them (samples the grid dropped)
        edges = torch.sort(torch.rand(2 * c, generator=gen, dtype=torch.float64)).values
        spans.append(edges.reshape(c, 2))
    spans = torch.cat(spans)
    got = distortion(w, spans, ray_indices, 4)
    for r in range(4):
        sel = ray_indices == r
        expect = _distortion_by_definition(w[sel], spans[sel]) if counts[r] else 0.0
        assert float(got[r]) == pytest.approx(expect, rel=1e-5, abs=1e-12)
    # One bin of length l holding all the weight: its own spread only, l / 3
    one = distortion(torch.ones(1), torch.tensor([[0.2, 0.5]]), torch.zeros(1, dtype=torch.long), 1)
    assert float(one) == pytest.approx(0.1, rel=1e-6)
    # Two thin bins of weight ½ each at distance D: w w |D| counted twice, (½)(½)·2D = D/2
    two = torch.tensor([[0.1, 0.1 + 1e-9], [0.7, 0.7 + 1e-9]])
    d = distortion(torch.full((2,), 0.5), two, torch.zeros(2, dtype=torch.long), 1)
    assert float(d) == pytest.approx(0.3, rel=1e-6)


def test_distortion_falls_as_the_weights_gather_and_its_gradient_says_so():
    k = 16
    spans = torch.stack((torch.arange(k) / k, (torch.arange(k) + 1.0) / k), -1)
    ri = torch.zeros(k, dtype=torch.long)
    fog = torch.full((k,), 0.9 / k, requires_grad=True)  # the same opacity spread along
    surface = torch.zeros(k)
    surface[7] = 0.9  # ... or in one bin
    spread = distortion(fog, spans, ri, 1)
    assert float(distortion(surface, spans, ri, 1)) < float(spread.detach()) / 10
    spread.sum().backward()
    # moving weight from the ends towards the middle lowers it: the gradient is largest at
    # the ends, smallest in the middle, and symmetric
    g = fog.grad
    assert float(g[0]) > float(g[k // 2]) and float(g[-1]) > float(g[k // 2 - 1])
    torch.testing.assert_close(g, g.flip(0))
    with pytest.raises(ValueError, match=r"expected \(M,\) and \(M, 2\)"):
        distortion(fog.detach(), spans[:, :1], ri, 1)


def test_sample_spans_are_each_samples_bin_on_the_rays_axis():
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    o = torch.tensor([[-3.0, 0.2, 0.1], [-3.0, 2.0, 0.0], [0.0, -3.0, 0.3]])
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    gen = torch.Generator().manual_seed(0)
    s = sample_rays(o, d, box, 16, jitter=True, generator=gen, spans=True)
    assert s.spans.shape == (len(s), 2)
    assert sample_rays(o, d, box, 16, jitter=False).spans is None  # only when asked
    # bin k of the ray's chord is [k, k + 1] / 16: found from where the sample lies
    t = ((s.positions - o[s.ray_indices]) * d[s.ray_indices]).sum(-1)
    k = torch.floor((t - 2.0) / 2.0 * 16)  # both hitting rays enter at t = 2, chord 2
    torch.testing.assert_close(s.spans, torch.stack((k, k + 1), -1) / 16)
    # a grid that keeps the half x < 0 only: the kept samples keep their own bins
    grid = OccupancyGrid(box, 4, 0.01, 0.3)
    front = s.positions[:, 0] < 0
    grid.occupied.zero_()
    grid.occupied[grid.cell_index(s.positions[front])] = True
    kept = sample_rays(o, d, box, 16, grid, True, torch.Generator().manual_seed(0), spans=True)
    assert len(kept) == int(front.sum()) == 8
    torch.testing.assert_close(kept.spans, s.spans[front])
