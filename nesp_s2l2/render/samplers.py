"""Ray samplers: scene box, stratified samples, scene contraction, and an occupancy grid that
skips empty space.

Bounded scenes (``contraction="none"``): only the part of a ray inside the scene box (an
axis-aligned box ``aabb (2, 3)`` = min, max corners in world space) is sampled; what lies
outside is the background. Inside, each ray gets ``num_samples`` stratified samples (one
jittered point per equal bin).

Unbounded scenes (``contraction="inf"`` or ``"l2"``, :func:`sample_rays_unbounded`): the
whole ray from its origin to a far distance is sampled, linearly in distance inside the box
and linearly in disparity outside it (mip-NeRF 360's s-space, NeRF++'s inverse-distance
sampling of the outside), and the field sees the positions through the scene contraction
of mip-NeRF 360 (:func:`contract`, as nerfstudio's ``SceneContraction``): identity in box
coordinates [−1, 1]³, everything else squeezed into the [−2, 2]³ cube (L∞ norm) or the ball
of radius 2 (L2 norm), divided by 2 so the field's inputs stay in [−1, 1]³.

An :class:`OccupancyGrid` over the field's input cube then drops the samples in cells known to
be empty, so the network only runs where there is something. Samples are returned packed
(:class:`RaySamples`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import nn

__all__ = [
    "CONTRACTIONS",
    "GRID_REFRESHES",
    "RaySamples",
    "ray_aabb",
    "normalize_positions",
    "contract",
    "uncontract",
    "field_coordinates",
    "sample_rays",
    "sample_rays_unbounded",
    "OccupancyGrid",
]

CONTRACTIONS = ("none", "inf", "l2")  # bounded box; unbounded with the L∞ or the L2 norm
GRID_REFRESHES = ("random", "nerfacc")  # which cells an update re-estimates, and the threshold


def _check_contraction(contraction: str) -> None:
    if contraction not in CONTRACTIONS:
        raise ValueError(f"contraction: expected one of {CONTRACTIONS}, got {contraction!r}")


def _norm(x: torch.Tensor, order: str) -> torch.Tensor:
    """``(..., 3)`` → ``(..., 1)`` L∞ or L2 norm; the L2 norm scaled by the L∞ one first, so
    coordinates up to the dtype's largest value do not overflow when squared."""
    big = x.abs().amax(-1, keepdim=True)
    if order == "inf":
        return big
    scale = big.clamp_min(torch.finfo(x.dtype).tiny)
    return big * torch.linalg.vector_norm(x / scale, dim=-1, keepdim=True)


@dataclass
class RaySamples:
    """Packed samples of N rays.

    Attributes:
        normalized: ``(M, 3)`` what the field takes, in [−1, 1]³: box coordinates (bounded),
            or the contracted box coordinates ÷ 2 (:func:`field_coordinates`).
        deltas: ``(M,)`` interval lengths (world units).
        ray_indices: ``(M,)`` int64 ray of each sample, ascending; samples of a ray in order.
        num_rays: N.
        aabb: ``(2, 3)`` the box of the box coordinates.
        contraction: ``"none"`` (bounded), ``"inf"`` or ``"l2"`` (:func:`contract`).
        spans: ``(M, 2)`` each sample's bin on its ray's normalized sampling axis s ∈ [0, 1]
            (start, end): the sampler's K bins per ray are each 1/K long on it (the bin index
            ÷ K in the box; mip-NeRF 360's s-space, even in disparity, outside it). What the
            distortion loss measures distances in (:func:`nesp_s2l2.render.volume.distortion`);
            None unless the sampler was asked for them (``spans=True``).

    ``positions`` ``(M, 3)``: the world positions, computed from ``normalized`` on demand
    (through :func:`uncontract` for an unbounded scene).
    """

    normalized: torch.Tensor
    deltas: torch.Tensor
    ray_indices: torch.Tensor
    num_rays: int
    aabb: torch.Tensor
    contraction: str = "none"
    spans: torch.Tensor | None = None

    def __len__(self) -> int:
        return int(self.deltas.shape[0])

    @property
    def positions(self) -> torch.Tensor:
        box = self.aabb.to(self.normalized.dtype)
        x = self.normalized
        if self.contraction != "none":
            x = uncontract(2.0 * x, self.contraction)
        return torch.addcmul(box[0], x + 1.0, 0.5 * (box[1] - box[0]))

    def subset(self, keep: torch.Tensor) -> RaySamples:
        """The samples where ``keep`` ``(M,)`` is True (order preserved)."""
        return RaySamples(
            self.normalized[keep],
            self.deltas[keep],
            self.ray_indices[keep],
            self.num_rays,
            self.aabb,
            self.contraction,
            None if self.spans is None else self.spans[keep],
        )


def ray_aabb(
    origins: torch.Tensor, directions: torch.Tensor, aabb: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Slab intersection of rays with a box.

    Args:
        origins, directions: ``(N, 3)`` ray origins and (unit) directions.
        aabb: ``(2, 3)`` box min and max corners.

    Returns:
        (t_near ``(N,)`` clamped at 0, t_far ``(N,)``, hit ``(N,)`` bool with t_far > t_near).
    """
    safe = torch.where(directions.abs() < 1e-12, torch.full_like(directions, 1e-12), directions)
    inv = 1.0 / safe
    t0 = (aabb[0] - origins) * inv
    t1 = (aabb[1] - origins) * inv
    t_near = torch.minimum(t0, t1).amax(-1).clamp_min(0.0)
    t_far = torch.maximum(t0, t1).amin(-1)
    return t_near, t_far, t_far > t_near


def normalize_positions(positions: torch.Tensor, aabb: torch.Tensor) -> torch.Tensor:
    """World positions ``(..., 3)`` → box coordinates in [−1, 1]³."""
    return (positions - aabb[0]) * (2.0 / (aabb[1] - aabb[0])) - 1.0


def contract(x: torch.Tensor, contraction: str = "inf") -> torch.Tensor:
    """mip-NeRF 360's scene contraction of box coordinates ``(..., 3)`` → ``(..., 3)``.

    f(x) = x where ‖x‖ ≤ 1, else (2 − 1/‖x‖) · x/‖x‖, with the L∞ norm (``"inf"``: the
    identity on the whole box [−1, 1]³, all of R³ onto the cube [−2, 2]³, the cube of our
    occupancy grid) or the L2 norm (``"l2"``: the identity on the unit ball, R³ onto the ball
    of radius 2). Continuous, and monotone along every ray that leaves the box: the norm of
    the image, 2 − 1/‖x‖, grows with ‖x‖. Finite (no NaN) for every finite input.
    """
    if contraction == "none" or contraction not in CONTRACTIONS:
        raise ValueError(f"contraction: expected 'inf' or 'l2', got {contraction!r}")
    rho = _norm(x, contraction)
    outside = rho.clamp_min(1.0)  # the formula only where ‖x‖ > 1: no division by small norms
    return torch.where(rho <= 1.0, x, (2.0 - 1.0 / outside) * (x / outside))


def uncontract(y: torch.Tensor, contraction: str = "inf") -> torch.Tensor:
    """The inverse of :func:`contract` on its image ``(..., 3)`` (norm < 2): where ‖y‖ > 1,
    x = y / (‖y‖ (2 − ‖y‖)), since ‖x‖ = 1 / (2 − ‖y‖)."""
    if contraction == "none" or contraction not in CONTRACTIONS:
        raise ValueError(f"contraction: expected 'inf' or 'l2', got {contraction!r}")
    rho = _norm(y, contraction)
    outside = rho.clamp(1.0, 2.0)
    return torch.where(rho <= 1.0, y, y / (outside * (2.0 - outside)))


def field_coordinates(
    positions: torch.Tensor, aabb: torch.Tensor, contraction: str = "none"
) -> torch.Tensor:
    """World positions ``(..., 3)`` → the field's inputs ``(..., 3)`` in [−1, 1]³: box
    coordinates (``"none"``), or the contracted box coordinates ÷ 2 (``"inf"``, ``"l2"``), so
    the positional encoding sees the domain it expects in both cases."""
    _check_contraction(contraction)
    x = normalize_positions(positions, aabb.to(positions.dtype))
    return x if contraction == "none" else 0.5 * contract(x, contraction)


def sample_rays(
    origins: torch.Tensor,
    directions: torch.Tensor,
    aabb: torch.Tensor,
    num_samples: int,
    grid: OccupancyGrid | None = None,
    jitter: bool = True,
    generator: torch.Generator | None = None,
    spans: bool = False,
) -> RaySamples:
    """Stratified samples inside the box, minus those in empty occupancy cells.

    Args:
        origins, directions: ``(N, 3)`` rays (unit directions).
        aabb: ``(2, 3)`` scene box.
        num_samples: stratified bins per ray across its chord through the box.
        grid: occupancy grid to skip empty cells (None: keep every sample).
        jitter: a uniform random point in each bin (training) or the bin centre (rendering).
        generator: random generator for the jitter.
        spans: also give each sample's bin on the ray's s-axis (``RaySamples.spans``, for the
            distortion loss; None without).

    Returns:
        Packed :class:`RaySamples`; δ of each sample is its bin length, its span (with
        ``spans``) its bin ``[k, k + 1] / num_samples``.
    """
    if num_samples < 1:
        raise ValueError(f"num_samples: must be positive, got {num_samples}")
    n = origins.shape[0]
    t_near, t_far, hit = ray_aabb(origins, directions, aabb)
    step = torch.where(hit, (t_far - t_near) / num_samples, torch.zeros_like(t_far))  # (N,)
    if jitter:  # one offset per ray, as nerfacc's stratified marching: every bin shifted by it
        u = torch.rand(n, generator=generator, device=origins.device, dtype=origins.dtype)
    else:
        u = torch.full((n,), 0.5, device=origins.device, dtype=origins.dtype)
    t_first = torch.addcmul(t_near, u, step)  # (N,) distance of each ray's first sample
    keep = hit[:, None]
    if grid is not None:
        keep = keep & grid.occupied_along(origins, directions, t_first, step, num_samples)
    # Packed by flat (ray, bin) index: one nonzero and 1-D gathers (index_select is several
    # times faster than 2-D advanced indexing on a CPU); positions go straight to box
    # coordinates, the affine map of the ray applied to the kept samples only.
    flat = keep.expand(n, num_samples).reshape(-1).nonzero().squeeze(1)
    ray_idx = torch.div(flat, num_samples, rounding_mode="floor")
    bin_idx = (flat - ray_idx * num_samples).to(origins.dtype)
    deltas = step.index_select(0, ray_idx)
    t = torch.addcmul(t_first.index_select(0, ray_idx), bin_idx, deltas)  # (M,)
    box = aabb.to(origins.dtype)
    d_box = directions * (2.0 / (box[1] - box[0]))  # (N, 3): box units per world unit
    normalized = torch.addcmul(
        normalize_positions(origins, box).index_select(0, ray_idx),
        d_box.index_select(0, ray_idx),
        t[:, None],
    )
    bins = torch.stack((bin_idx, bin_idx + 1.0), -1) / num_samples if spans else None
    return RaySamples(normalized, deltas, ray_idx, n, aabb, spans=bins)


def sample_rays_unbounded(
    origins: torch.Tensor,
    directions: torch.Tensor,
    aabb: torch.Tensor,
    num_samples: int,
    outer_samples: int,
    far: float,
    contraction: str = "inf",
    grid: OccupancyGrid | None = None,
    jitter: bool = True,
    generator: torch.Generator | None = None,
    near: float = 0.0,
    spans: bool = False,
) -> RaySamples:
    """Stratified samples along whole rays of an unbounded scene, minus those in empty cells.

    Every ray is sampled from its origin (t = 0) to ``t_far = far`` × the box's longest side
    (world units). With box coordinates x(t) = o′ + t·d′ of the ray (g = ‖d′‖∞ box units per
    world unit), the chord [t₀, t₁] through the box (for a ray that misses it, t₀ = t₁ = its
    closest approach to the box centre, where ρ₀ = ‖x(t₀)‖∞ > 1; ρ₀ = 1 on the box faces),
    a = ``num_samples`` / 2 and b = ``outer_samples`` / 2, each distance t has the sample
    coordinate

    - S(t) = a·g·(t − t₀) inside the box: linear in t, a chord through the box centre gets
      ``num_samples`` bins (the bounded sampler's bins);
    - S(t) = S(t₁) + b·δ/(ρ₀/g + δ) behind it (δ = t − t₁) and S(t) = −b·δ/(ρ₀/g + δ) in
      front of it (δ = t₀ − t): linear in the disparity 1/(ρ₀ + g·δ), the point ρ₀/g before
      the box face taken as the origin (NeRF++'s inverse distance, mip-NeRF 360's s-space):
      at most ``outer_samples`` / 2 bins on each side. For a ray that leaves a box face
      straight, ρ₀ + g·δ = ‖x‖∞ and S is b × the contracted distance from the face (the norm
      of :func:`contract` is 2 − 1/‖x‖): the bins are even in the contracted space.

    The bins are the unit intervals [S(0) + k, S(0) + k + 1] cut at S(t_far) (at most
    ``num_samples + outer_samples`` per ray, the last one shorter), each sampled at the same
    offset per ray (as :func:`sample_rays`); a bin's δ is its length in world units, so the δ
    of a ray add up to t_far. The samples' positions are the field's inputs
    (:func:`field_coordinates`); the light that is left at t_far is the background's.

    Args:
        origins, directions: ``(N, 3)`` rays (unit directions).
        aabb: ``(2, 3)`` scene box (where the contraction is the identity).
        num_samples, outer_samples: bins across the box and outside it (above).
        far: the far end of the rays, in box lengths (the longest side).
        contraction: ``"inf"`` or ``"l2"`` (:func:`contract`).
        grid: an occupancy grid with the same contraction (None: keep every sample).
        jitter, generator: as :func:`sample_rays`.
        near: samples closer to the ray origin than this (world units) are dropped, as if
            that space were empty (no scene lies within ``near`` of a camera): the space just
            in front of the cameras, which few views see, cannot hold floaters.
        spans: also give each sample's bin on the ray's s-axis (``RaySamples.spans``: its
            S-interval from S(0), ÷ the bins per ray; None without).

    Returns:
        Packed :class:`RaySamples` with ``contraction`` set.
    """
    if not 0.0 <= near < math.inf:
        raise ValueError(f"near: must be a finite distance >= 0 (world units), got {near}")
    if num_samples < 1:
        raise ValueError(f"num_samples: must be positive, got {num_samples}")
    if outer_samples < 1:
        raise ValueError(f"outer_samples: must be positive, got {outer_samples}")
    if not far > 0 or not math.isfinite(far):
        raise ValueError(f"far: must be a positive finite number of box lengths, got {far}")
    if contraction == "none":
        raise ValueError("contraction: sample_rays_unbounded needs 'inf' or 'l2', got 'none'")
    _check_contraction(contraction)
    if grid is not None and grid.contraction != contraction:
        raise ValueError(
            f"grid: its contraction {grid.contraction!r} is not the sampler's {contraction!r}"
        )
    n, dtype = origins.shape[0], origins.dtype
    box = aabb.to(dtype)
    half = 0.5 * (box[1] - box[0])  # (3,)
    t_far = float(far * 2.0 * half.max())
    # The distance map in float64: near t_far, 1 − σ below is ~1/(2·far), and float32 would
    # put the far samples up to ~1e-3 of their distance off.
    o = normalize_positions(origins, box).double()  # (N, 3) box coordinates
    d = (directions / half).double()  # (N, 3) box units per world unit
    g = d.abs().amax(-1)  # (N,)
    t_in, t_out, hit = ray_aabb(origins.double(), directions.double(), box.double())
    closest = -(o * d).sum(-1) / (d * d).sum(-1)
    t0 = torch.where(hit, t_in, closest).clamp(0.0, t_far)
    t1 = torch.where(hit, t_out, closest).clamp(0.0, t_far)
    rho = torch.where(hit, 1.0, (o + t0[:, None] * d).abs().amax(-1)).clamp_min(1.0)
    a, b = 0.5 * num_samples, 0.5 * outer_samples
    h = rho / g  # (N,) the disparity's origin, ρ₀/g before the box face (world units)
    inner = a * g * (t1 - t0)  # (N,) S-length of the chord

    def outside(delta: torch.Tensor) -> torch.Tensor:  # S-distance from the box face, (N,)
        return b * delta / (h + delta)

    s_near = -outside(t0)
    s_far = inner + outside(t_far - t1)
    count = num_samples + outer_samples
    k = torch.arange(count + 1, device=origins.device, dtype=torch.float64)
    edges = torch.minimum(s_near[:, None] + k, s_far[:, None])  # (N, K + 1)

    def distance(s: torch.Tensor) -> torch.Tensor:  # S → t, (N, K′), inverse of S(t)
        front = (-s).clamp_min(0.0) / b  # σ in [0, 1): δ = h·σ/(1 − σ)
        back = (s - inner[:, None]).clamp_min(0.0) / b
        t = t0[:, None] + torch.minimum(s.clamp_min(0.0), inner[:, None]) / (a * g)[:, None]
        return t + h[:, None] * (back / (1.0 - back) - front / (1.0 - front))

    t_edges = distance(edges)
    t_edges[:, 0] = 0.0  # exactly the origin and the far end: the bins tile [0, t_far]
    t_edges = torch.where(edges >= s_far[:, None], t_far, t_edges)
    if jitter:
        u = torch.rand(n, generator=generator, device=origins.device, dtype=dtype).double()
    else:
        u = torch.full((n,), 0.5, device=origins.device, dtype=torch.float64)
    lower, upper = edges[:, :-1], edges[:, 1:]
    t_mid = distance(torch.addcmul(lower, u[:, None], upper - lower))  # (N, K)
    valid = lower < s_far[:, None]
    if near > 0.0:
        valid &= t_mid >= near
    flat = valid.reshape(-1).nonzero().squeeze(1)
    ray_idx = torch.div(flat, count, rounding_mode="floor")
    t = t_mid.reshape(-1).index_select(0, flat)
    deltas = (t_edges[:, 1:] - t_edges[:, :-1]).reshape(-1).index_select(0, flat)
    x = torch.addcmul(o.index_select(0, ray_idx), d.index_select(0, ray_idx), t[:, None])
    normalized = (0.5 * contract(x, contraction)).to(dtype)
    deltas = deltas.to(dtype)
    bins = None
    if spans:  # each bin on the ray's s-axis [0, 1]: its S-interval from the origin's, ÷ K
        span_s = torch.stack((lower, upper), -1) - s_near[:, None, None]
        bins = (span_s / count).reshape(-1, 2).index_select(0, flat).to(dtype)
    samples = RaySamples(normalized, deltas, ray_idx, n, aabb, contraction, bins)
    return samples if grid is None else samples.subset(grid.occupied_at_field(normalized))


class OccupancyGrid(nn.Module):
    """A ``R³`` grid over the field's input cube [−1, 1]³ marking cells whose density is worth
    sampling: the scene box for a bounded scene, the contracted cube [−2, 2]³ (÷ 2,
    :func:`field_coordinates`) for an unbounded one.

    Each cell keeps a running density estimate d ← max(decay · d, σ(x)) at a random point x
    of the cell, refreshed by :meth:`update`; a cell is occupied while
    1 − exp(−d · step) > threshold, ``step`` the sampler's bin length (nerfacc's rule). In a
    contracted grid the step of a cell outside the box is the world length of a bin there:
    ``outer_step_scale`` × ``step`` × ρ², ρ = 1/(2 − ‖y‖) the world norm (box coordinates)
    of the cell centre y (contracted), as the inverse contraction stretches the distance from
    the box by ρ². All cells start occupied (but the corners of an L2-contracted cube, outside
    the ball of radius 2 that no point maps to: never). Buffers travel with ``state_dict``.

    The grid owns its training schedule, as nerfacc's ``OccupancyGrid.update_every_n_steps``
    does: nothing is estimated during ``warmup_steps`` steps, then ``update_fraction`` of the
    cells are refreshed every ``update_every`` steps, starting at step ``warmup_steps``.

    ``refresh`` picks which cells an update re-estimates and the threshold:

    - ``"random"``: ``update_fraction`` of the cells, drawn at random; the fixed threshold;
    - ``"nerfacc"`` (nerfacc's ``OccGridEstimator``): as many random cells plus as many of the
      occupied cells (all of them when fewer), and the threshold min(mean opacity of the
      estimated cells with a positive density, ``threshold``), which keeps the densest cells
      of a field that is faint everywhere.

    Args:
        aabb: ``(2, 3)`` scene box.
        resolution: R cells per axis.
        threshold: opacity threshold of one sampling step.
        decay: per-update decay of the running density.
        warmup_steps: training steps before the first estimate.
        update_every: training steps between refreshes.
        update_fraction: share of the cells refreshed each time.
        contraction: ``"none"`` (a grid over the box), ``"inf"`` or ``"l2"`` (over the
            contracted cube, :func:`contract`).
        outer_step_scale: a contracted grid's bin length outside the box ÷ inside, in
            contracted units (``num_samples / outer_samples`` of
            :func:`sample_rays_unbounded`).
        refresh: ``"random"`` or ``"nerfacc"`` (above).
    """

    def __init__(
        self,
        aabb: torch.Tensor,
        resolution: int = 64,
        threshold: float = 0.01,
        decay: float = 0.95,
        warmup_steps: int = 0,
        update_every: int = 16,
        update_fraction: float = 1.0,
        contraction: str = "none",
        outer_step_scale: float = 1.0,
        refresh: str = "random",
    ) -> None:
        super().__init__()
        if resolution < 1:
            raise ValueError(f"resolution: must be positive, got {resolution}")
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"threshold: must be in (0, 1), got {threshold}")
        _check_contraction(contraction)
        if refresh not in GRID_REFRESHES:
            raise ValueError(f"refresh: expected one of {GRID_REFRESHES}, got {refresh!r}")
        if not outer_step_scale > 0:
            raise ValueError(f"outer_step_scale: must be positive, got {outer_step_scale}")
        self.resolution = int(resolution)
        self.threshold = float(threshold)
        self.decay = float(decay)
        if update_every < 1:
            raise ValueError(f"update_every: must be positive, got {update_every}")
        self.warmup_steps = int(warmup_steps)
        self.update_every = int(update_every)
        self.update_fraction = float(update_fraction)
        self.contraction = contraction
        self.refresh = refresh
        self.register_buffer("aabb", torch.as_tensor(aabb, dtype=torch.float32).clone())
        r = self.resolution
        self.register_buffer("density", torch.full((r * r * r,), float("inf")))
        self.register_buffer("occupied", torch.ones(r * r * r, dtype=torch.bool))
        # Times the grid was found empty and re-seeded (the model's guard, :meth:`reseed`)
        self.register_buffer("reseeds", torch.zeros((), dtype=torch.int64))
        step_scale = reachable = None
        if contraction != "none":  # (R³,) world bin length of each cell ÷ the box's
            cells = torch.arange(r * r * r)
            ijk = torch.stack((cells // (r * r), (cells // r) % r, cells % r), -1).double()
            centre = (ijk + 0.5) * (4.0 / r) - 2.0  # contracted coordinates
            norm = _norm(centre, contraction)[:, 0]
            world = 1.0 / (2.0 - norm.clamp(1.0, 2.0 - 1.0 / r))
            step_scale = torch.where(norm <= 1.0, 1.0, outer_step_scale * world**2).float()
            # The L2 contraction's image is the ball of radius 2: the cube's corner cells
            # outside it are never sampled, and stay empty.
            lo, hi = ijk * (4.0 / r) - 2.0, (ijk + 1.0) * (4.0 / r) - 2.0
            nearest = torch.minimum(torch.maximum(torch.zeros_like(lo), lo), hi)
            reachable = _norm(nearest, contraction)[:, 0] < 2.0
            self.occupied.copy_(reachable)
        self.register_buffer("step_scale", step_scale, persistent=False)
        self.register_buffer("reachable", reachable, persistent=False)

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs) -> None:
        # checkpoints from before the empty-grid guard have no counter: none re-seeded then
        state_dict.setdefault(prefix + "reseeds", torch.zeros((), dtype=torch.int64))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def cell_index(self, positions: torch.Tensor) -> torch.Tensor:
        """Flat cell index ``(...)`` of world positions ``(..., 3)`` (clamped into the grid)."""
        if self.contraction != "none":
            coords = field_coordinates(positions, self.aabb, self.contraction)
            return self.field_cell_index(coords)
        r = self.resolution
        aabb = self.aabb.to(positions.dtype)
        scale = r / (aabb[1] - aabb[0])
        # Cell coordinates, clamped and truncated in place, then flattened by one product with
        # the strides (r², r, 1): integer-valued floats below 2^24 are exact.
        ijk = torch.addcmul(-aabb[0] * scale, positions, scale).clamp_(0, r - 1).trunc_()
        strides = torch.tensor([r * r, r, 1], dtype=positions.dtype, device=positions.device)
        return (ijk @ strides).long()

    def field_cell_index(self, coords: torch.Tensor) -> torch.Tensor:
        """Flat cell index ``(...)`` of the field's inputs ``(..., 3)`` in [−1, 1]³ (box
        coordinates, or contracted ÷ 2: :func:`field_coordinates`), clamped into the grid."""
        r = self.resolution
        ijk = ((coords + 1.0) * (0.5 * r)).clamp_(0, r - 1).trunc_()
        strides = torch.tensor([r * r, r, 1], dtype=coords.dtype, device=coords.device)
        return (ijk @ strides).long()

    def occupied_at(self, positions: torch.Tensor) -> torch.Tensor:
        """``(..., 3)`` world positions → ``(...)`` bool, True in occupied cells."""
        return self.occupied[self.cell_index(positions)]

    def occupied_at_field(self, coords: torch.Tensor) -> torch.Tensor:
        """``(..., 3)`` field inputs (:meth:`field_cell_index`) → ``(...)`` bool, True in
        occupied cells."""
        return self.occupied[self.field_cell_index(coords)]

    def occupied_along(
        self,
        origins: torch.Tensor,
        directions: torch.Tensor,
        t_first: torch.Tensor,
        step: torch.Tensor,
        num_samples: int,
    ) -> torch.Tensor:
        """Occupancy at the evenly spaced distances t_first + k·step, k = 0 … S−1, along
        rays ``(N, 3)`` (``t_first``, ``step`` ``(N,)``): ``(N, S)`` bool, the same as
        :meth:`occupied_at` of the points o + t·d. Over the box, each axis's cell coordinate
        is affine in k, so it is one ``(N, S)`` product per axis and no point is made in world
        space; a contracted grid looks up the points themselves."""
        if self.contraction != "none":
            k = torch.arange(num_samples, device=origins.device, dtype=origins.dtype)
            t = torch.addcmul(t_first[:, None], k, step[:, None])  # (N, S)
            points = torch.addcmul(origins[:, None, :], directions[:, None, :], t[..., None])
            return self.occupied_at(points)
        r = self.resolution
        aabb = self.aabb.to(origins.dtype)
        scale = r / (aabb[1] - aabb[0])
        start = torch.addcmul((origins - aabb[0]) * scale, directions * scale, t_first[:, None])
        slope = directions * (scale * step[:, None])  # (N, 3): cell units per bin
        k = torch.arange(num_samples, device=origins.device, dtype=origins.dtype)
        cells = None
        for axis, stride in enumerate((r * r, r, 1)):
            c = torch.addcmul(start[:, axis, None], k, slope[:, axis, None])  # (N, S)
            c.clamp_(0, r - 1).trunc_()
            cells = c.mul_(stride) if cells is None else cells.add_(c, alpha=stride)
        flat = cells.to(torch.int64).reshape(-1)
        return self.occupied.index_select(0, flat).reshape(-1, num_samples)

    @property
    def occupied_fraction(self) -> float:
        return float(self.occupied.float().mean())

    @property
    def empty(self) -> bool:
        """True when no cell is occupied: every sample would be dropped."""
        return not bool(self.occupied.any())

    @torch.no_grad()
    def reseed(self) -> None:
        """Start over: every cell occupied and unestimated (the next update re-estimates all
        of them), as at construction; counts the re-seed in ``reseeds``."""
        self.density.fill_(float("inf"))
        if self.reachable is None:
            self.occupied.fill_(True)
        else:
            self.occupied.copy_(self.reachable)
        self.reseeds += 1

    def warming_up(self, step: int) -> bool:
        """True before training step ``warmup_steps`` (no estimate yet: every cell counts)."""
        return step < self.warmup_steps

    def update_every_n_steps(
        self,
        step: int,
        density_fn: Callable[[torch.Tensor], torch.Tensor],
        step_size: float,
        generator: torch.Generator | None = None,
    ) -> bool:
        """The schedule, called before training step ``step`` (0-based): :meth:`update`
        with ``update_fraction`` at steps ``warmup_steps + k · update_every``; returns whether
        it updated."""
        if self.warming_up(step) or (step - self.warmup_steps) % self.update_every:
            return False
        self.update(density_fn, step_size, generator, self.update_fraction)
        return True

    def _cells_to_update(self, fraction: float, generator: torch.Generator | None) -> torch.Tensor:
        """Flat indices of the cells an update re-estimates (may repeat)."""
        r = self.resolution
        device = self.density.device
        n = r * r * r
        if fraction >= 1.0 or bool(torch.isinf(self.density).any()):
            return torch.arange(n, device=device)  # all cells until each has an estimate
        # Drawn with replacement, as nerfacc's update does: a permutation of all R³
        # cells cost as much as the density evaluation itself (~20 ms at 64³ on a core).
        count = max(1, int(n * fraction))
        cells = torch.randint(n, (count,), generator=generator, device=device)
        if self.refresh == "nerfacc":  # and as many of the occupied cells (all when fewer)
            occupied = self.occupied.nonzero().squeeze(1)
            if len(occupied) > count:
                pick = torch.randint(len(occupied), (count,), generator=generator, device=device)
                occupied = occupied[pick]
            cells = torch.cat((cells, occupied))
        return cells

    @torch.no_grad()
    def update(
        self,
        density_fn: Callable[[torch.Tensor], torch.Tensor],
        step_size: float,
        generator: torch.Generator | None = None,
        fraction: float = 1.0,
        chunk: int = 65536,
    ) -> None:
        """Re-estimate the density of (a random ``fraction`` of) the cells.

        Args:
            density_fn: the field's inputs ``(M, 3)`` in [−1, 1]³ (box coordinates, or
                contracted ÷ 2) → densities ``(M,)``.
            step_size: the sampler's typical bin length in the box (world units).
            generator: random generator (the same seed on every data-parallel rank keeps
                the grids identical).
            fraction: share of cells refreshed this time, drawn at random with replacement
                (all when 1, and always all until every cell has been estimated once); with
                ``refresh="nerfacc"`` as many occupied cells besides.
        """
        r = self.resolution
        device = self.density.device
        cells = self._cells_to_update(fraction, generator)
        ijk = torch.stack((cells // (r * r), (cells // r) % r, cells % r), dim=-1).float()
        u = torch.rand(ijk.shape, generator=generator, device=device)
        normalized = (ijk + u) * (2.0 / r) - 1.0
        sigma = torch.cat(
            [density_fn(normalized[i : i + chunk]) for i in range(0, len(cells), chunk)]
        )
        old = self.density[cells]
        old = torch.where(torch.isinf(old), torch.zeros_like(old), old)
        self.density[cells] = torch.maximum(old * self.decay, sigma.float())
        finite = torch.where(
            torch.isinf(self.density), torch.zeros_like(self.density), self.density
        )
        if self.step_scale is None and self.refresh == "random":
            opacity = 1.0 - torch.exp(-finite * step_size)
            self.occupied.copy_((opacity > self.threshold) | torch.isinf(self.density))
            return
        step = step_size if self.step_scale is None else step_size * self.step_scale
        opacity = 1.0 - torch.exp(-finite * step)
        threshold = self.threshold
        if self.refresh == "nerfacc":  # min(mean opacity of the cells with a density, thre)
            positive = opacity[(finite > 0) & ~torch.isinf(self.density)]
            if len(positive):
                threshold = min(threshold, float(positive.mean()))
        occupied = (opacity > threshold) | torch.isinf(self.density)
        self.occupied.copy_(occupied if self.reachable is None else occupied & self.reachable)

    def extra_repr(self) -> str:
        return (
            f"resolution={self.resolution}, threshold={self.threshold}, decay={self.decay}, "
            f"contraction={self.contraction}, refresh={self.refresh}"
        )
