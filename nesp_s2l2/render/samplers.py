"""Ray samplers: scene box, stratified samples, and an occupancy grid that skips empty space.

Only the part of a ray inside the scene box (an axis-aligned box ``aabb (2, 3)`` = min, max
corners in world space) is sampled; what lies outside is the background. Inside, each ray gets
``num_samples`` stratified samples (one jittered point per equal bin); an
:class:`OccupancyGrid` then drops the samples in cells known to be empty, so the network only
runs where there is something. Samples are returned packed (:class:`RaySamples`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import nn

__all__ = ["RaySamples", "ray_aabb", "normalize_positions", "sample_rays", "OccupancyGrid"]


@dataclass
class RaySamples:
    """Packed samples of N rays.

    Attributes:
        normalized: ``(M, 3)`` positions in box coordinates, [−1, 1]³ (what the field takes).
        deltas: ``(M,)`` interval lengths (world units).
        ray_indices: ``(M,)`` int64 ray of each sample, ascending; samples of a ray in order.
        num_rays: N.
        aabb: ``(2, 3)`` the box of the box coordinates.

    ``positions`` ``(M, 3)``: the world positions, computed from ``normalized`` on demand.
    """

    normalized: torch.Tensor
    deltas: torch.Tensor
    ray_indices: torch.Tensor
    num_rays: int
    aabb: torch.Tensor

    def __len__(self) -> int:
        return int(self.deltas.shape[0])

    @property
    def positions(self) -> torch.Tensor:
        box = self.aabb.to(self.normalized.dtype)
        return torch.addcmul(box[0], self.normalized + 1.0, 0.5 * (box[1] - box[0]))

    def subset(self, keep: torch.Tensor) -> RaySamples:
        """The samples where ``keep`` ``(M,)`` is True (order preserved)."""
        return RaySamples(
            self.normalized[keep],
            self.deltas[keep],
            self.ray_indices[keep],
            self.num_rays,
            self.aabb,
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


def sample_rays(
    origins: torch.Tensor,
    directions: torch.Tensor,
    aabb: torch.Tensor,
    num_samples: int,
    grid: OccupancyGrid | None = None,
    jitter: bool = True,
    generator: torch.Generator | None = None,
) -> RaySamples:
    """Stratified samples inside the box, minus those in empty occupancy cells.

    Args:
        origins, directions: ``(N, 3)`` rays (unit directions).
        aabb: ``(2, 3)`` scene box.
        num_samples: stratified bins per ray across its chord through the box.
        grid: occupancy grid to skip empty cells (None: keep every sample).
        jitter: a uniform random point in each bin (training) or the bin centre (rendering).
        generator: random generator for the jitter.

    Returns:
        Packed :class:`RaySamples`; δ of each sample is its bin length.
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
    return RaySamples(normalized, deltas, ray_idx, n, aabb)


class OccupancyGrid(nn.Module):
    """A ``R³`` grid over the scene box marking cells whose density is worth sampling.

    Each cell keeps a running density estimate d ← max(decay · d, σ(x)) at a random point x
    of the cell, refreshed by :meth:`update`; a cell is occupied while
    1 − exp(−d · step) > threshold, ``step`` the sampler's bin length (nerfacc's rule). All
    cells start occupied. Buffers travel with ``state_dict``.

    The grid owns its training schedule, as nerfacc's ``OccupancyGrid.update_every_n_steps``
    does: nothing is estimated during ``warmup_steps`` steps, then ``update_fraction`` of the
    cells are refreshed every ``update_every`` steps, starting at step ``warmup_steps``.

    Args:
        aabb: ``(2, 3)`` scene box.
        resolution: R cells per axis.
        threshold: opacity threshold of one sampling step.
        decay: per-update decay of the running density.
        warmup_steps: training steps before the first estimate.
        update_every: training steps between refreshes.
        update_fraction: share of the cells refreshed each time.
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
    ) -> None:
        super().__init__()
        if resolution < 1:
            raise ValueError(f"resolution: must be positive, got {resolution}")
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"threshold: must be in (0, 1), got {threshold}")
        self.resolution = int(resolution)
        self.threshold = float(threshold)
        self.decay = float(decay)
        if update_every < 1:
            raise ValueError(f"update_every: must be positive, got {update_every}")
        self.warmup_steps = int(warmup_steps)
        self.update_every = int(update_every)
        self.update_fraction = float(update_fraction)
        self.register_buffer("aabb", torch.as_tensor(aabb, dtype=torch.float32).clone())
        r = self.resolution
        self.register_buffer("density", torch.full((r * r * r,), float("inf")))
        self.register_buffer("occupied", torch.ones(r * r * r, dtype=torch.bool))

    def cell_index(self, positions: torch.Tensor) -> torch.Tensor:
        """Flat cell index ``(...)`` of world positions ``(..., 3)`` (clamped into the grid)."""
        r = self.resolution
        aabb = self.aabb.to(positions.dtype)
        scale = r / (aabb[1] - aabb[0])
        # Cell coordinates, clamped and truncated in place, then flattened by one product with
        # the strides (r², r, 1): integer-valued floats below 2^24 are exact.
        ijk = torch.addcmul(-aabb[0] * scale, positions, scale).clamp_(0, r - 1).trunc_()
        strides = torch.tensor([r * r, r, 1], dtype=positions.dtype, device=positions.device)
        return (ijk @ strides).long()

    def occupied_at(self, positions: torch.Tensor) -> torch.Tensor:
        """``(..., 3)`` world positions → ``(...)`` bool, True in occupied cells."""
        return self.occupied[self.cell_index(positions)]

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
        :meth:`occupied_at` of the points o + t·d. Each axis's cell coordinate is affine in k,
        so it is one ``(N, S)`` product per axis and no point is made in world space."""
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
            density_fn: normalized box positions ``(M, 3)`` in [−1, 1]³ → densities ``(M,)``.
            step_size: the sampler's typical bin length (world units).
            generator: random generator (the same seed on every data-parallel rank keeps
                the grids identical).
            fraction: share of cells refreshed this time, drawn at random with replacement
                (all when 1, and always all until every cell has been estimated once).
        """
        r = self.resolution
        device = self.density.device
        n = r * r * r
        if fraction >= 1.0 or bool(torch.isinf(self.density).any()):
            cells = torch.arange(n, device=device)  # all cells until each has an estimate
        else:
            # Drawn with replacement, as nerfacc's update does: a permutation of all R³
            # cells cost as much as the density evaluation itself (~20 ms at 64³ on a core).
            count = max(1, int(n * fraction))
            cells = torch.randint(n, (count,), generator=generator, device=device)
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
        opacity = 1.0 - torch.exp(-finite * step_size)
        self.occupied.copy_((opacity > self.threshold) | torch.isinf(self.density))

    def extra_repr(self) -> str:
        return f"resolution={self.resolution}, threshold={self.threshold}, decay={self.decay}"
