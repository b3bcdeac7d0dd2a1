"""The assembled polarimetric radiance field: sampler → field → compositing → head.

Data flow for a batch of rays (``d`` camera ray directions, ``z = −d`` propagation):

1. :func:`nesp_s2l2.render.sample_rays` — stratified samples in the scene box, minus empty
   occupancy cells (packed);
2. :class:`nesp_s2l2.fields.RadianceField` — density σ and raw head outputs per sample;
3. ``head.linear`` — the compositable quantity (S2L2 values, or Stokes in the head's world
   frame of z); composited with the volume weights, plus the background field's value at z
   times the remaining transmittance;
4. ``head.to_camera`` — Stokes in the rays' Mitsuba camera frames.

The model also owns its training policy, as nerfacc's estimators do: the loss
(:meth:`PolarRadianceModel.loss`) and the occupancy-grid schedule
(:meth:`PolarRadianceModel.before_train_step`: coarse sampling during the warm-up, then a grid
refresh every ``sampler.grid_update_every`` steps). The training loop only calls them.
"""

from __future__ import annotations

import torch
from torch import nn

from nesp_s2l2.fields.heads import build_head
from nesp_s2l2.fields.mlp import BackgroundField, RadianceField
from nesp_s2l2.model.config import ModelConfig, SamplerConfig
from nesp_s2l2.render.samplers import OccupancyGrid, sample_rays
from nesp_s2l2.render.volume import accumulate, render_weights, transmittance_before

__all__ = ["PolarRadianceModel", "padded_box", "stokes_loss"]


def padded_box(scene_bbox: torch.Tensor, padding: float) -> torch.Tensor:
    """``(2, 3)`` box grown by ``padding`` × its size on every side."""
    box = torch.as_tensor(scene_bbox, dtype=torch.float32)
    size = box[1] - box[0]
    if bool((size <= 0).any()):
        raise ValueError(f"scene_bbox: needs max > min on every axis, got {box.tolist()}")
    return torch.stack((box[0] - padding * size, box[1] + padding * size))


def stokes_loss(
    pred: torch.Tensor,
    target: torch.Tensor,
    weights: torch.Tensor,
    mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """Weighted mean squared error of camera-frame Stokes vectors.

    Args:
        pred, target: ``(N, C, 4)`` Stokes (s0..s3) per ray and colour channel.
        weights: ``(4,)`` weight of each Stokes component.
        mask: optional ``(N, C, 4)`` bool, True where the target was observed; unobserved
            entries carry no loss and no gradient whatever their target value (NaN
            included), and the mean is over observed entries only (0 when there are none).
    """
    if mask is None:
        return ((pred - target) ** 2 * weights).mean()
    if mask.shape != pred.shape or mask.dtype != torch.bool:
        raise ValueError(
            f"mask: expected a bool tensor shaped like pred {tuple(pred.shape)}, got "
            f"{mask.dtype} {tuple(mask.shape)}"
        )
    # where() on the difference, not on the square: its gradient never touches the target
    diff = torch.where(mask, pred - target, torch.zeros((), dtype=pred.dtype, device=pred.device))
    return (diff**2 * weights).sum() / mask.sum().clamp_min(1)


class PolarRadianceModel(nn.Module):
    """Field + background + head + occupancy grid over one scene box.

    Args:
        model: :class:`ModelConfig` (head, sizes).
        sampler: :class:`SamplerConfig`.
        aabb: ``(2, 3)`` scene box used for sampling (already padded).
        channels: colour channels C.
    """

    def __init__(
        self, model: ModelConfig, sampler: SamplerConfig, aabb: torch.Tensor, channels: int
    ) -> None:
        super().__init__()
        self.head = build_head(model.head, channels)
        self.field = RadianceField(
            self.head.num_outputs,
            pos_frequencies=model.pos_frequencies,
            dir_frequencies=model.dir_frequencies,
            width=model.width,
            depth=model.depth,
            skip=model.skip,
            view_width=model.view_width,
            density_bias=model.density_bias,
        )
        self.background = (
            BackgroundField(
                self.head.num_outputs,
                dir_frequencies=model.background_frequencies,
                width=model.background_width,
                depth=model.background_depth,
            )
            if model.background
            else None
        )
        self.register_buffer("aabb", torch.as_tensor(aabb, dtype=torch.float32).clone())
        self.num_samples = sampler.num_samples
        self.warmup_samples = min(sampler.warmup_samples, sampler.num_samples)
        self.warming_up = False  # True: coarse sampling until the grid has been estimated
        self.grid_warmup = sampler.grid_warmup
        self.grid_update_every = sampler.grid_update_every
        self.grid_update_fraction = sampler.grid_update_fraction
        self.early_stop_eps = sampler.early_stop_eps
        self.alpha_threshold = sampler.alpha_threshold
        self.grid = (
            OccupancyGrid(
                self.aabb, sampler.grid_resolution, sampler.grid_threshold, sampler.grid_decay
            )
            if sampler.occupancy
            else None
        )
        self.channels = channels

    @property
    def step_size(self) -> float:
        """Typical sampling step: the box diagonal ÷ samples per ray."""
        return float(torch.linalg.vector_norm(self.aabb[1] - self.aabb[0])) / self.num_samples

    def render_linear(
        self,
        origins: torch.Tensor,
        directions: torch.Tensor,
        jitter: bool = False,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, dict]:
        """Composited head quantity ``(N, K)`` of rays ``(N, 3)``, and render statistics
        (``samples``: network evaluations, ``opacity`` ``(N,)``)."""
        z = -directions
        count = self.warmup_samples if self.warming_up else self.num_samples
        samples = sample_rays(origins, directions, self.aabb, count, self.grid, jitter, generator)
        n = origins.shape[0]
        if self.grid is not None and not self.warming_up and len(samples):
            samples = self._skip_invisible(samples, n)
        ri = samples.ray_indices
        zs = z[ri]
        sigma, raw = self.field(samples.normalized, zs)
        lin = self.head.linear(raw, zs)
        weights, trans = render_weights(sigma, samples.deltas, ri, n)
        out = accumulate(lin, weights, ri, n)
        if self.background is not None:
            bg = self.head.linear(self.background(z), z)
            out = out + trans.unsqueeze(-1) * bg
        return out, {"samples": len(samples), "opacity": 1.0 - trans}

    def forward(
        self,
        origins: torch.Tensor,
        directions: torch.Tensor,
        camera_frames: torch.Tensor,
        jitter: bool = False,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, dict]:
        """Camera-frame Stokes ``(N, C, 4)`` of rays (origins, directions ``(N, 3)``,
        Mitsuba camera frames ``(N, 3, 3)``), and render statistics."""
        lin, stats = self.render_linear(origins, directions, jitter, generator)
        stats["linear"] = lin
        return self.head.to_camera(lin, -directions, camera_frames), stats

    @torch.no_grad()
    def _skip_invisible(self, samples, num_rays: int):
        """nerfacc-style pruning with a density-only pass without gradients: drop samples
        that the light barely reaches (T < early_stop_eps) or that are nearly transparent
        (α < alpha_threshold)."""
        if self.early_stop_eps <= 0 and self.alpha_threshold <= 0:
            return samples
        sigma = self.field.density(samples.normalized)
        keep = torch.ones_like(sigma, dtype=torch.bool)
        if self.early_stop_eps > 0:
            trans = transmittance_before(sigma, samples.deltas, samples.ray_indices, num_rays)
            keep &= trans > self.early_stop_eps
        if self.alpha_threshold > 0:
            keep &= (1.0 - torch.exp(-sigma * samples.deltas)) > self.alpha_threshold
        return samples.subset(keep)

    def loss(
        self,
        pred: torch.Tensor,
        target: torch.Tensor,
        weights: torch.Tensor,
        mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The training loss of a batch: :func:`stokes_loss` (shapes there)."""
        return stokes_loss(pred, target, weights, mask)

    def before_train_step(self, step: int, generator: torch.Generator | None = None) -> None:
        """The occupancy-grid schedule, called before training step ``step`` (0-based).

        Until ``grid_warmup`` steps every cell counts as occupied and rays use the coarse
        ``warmup_samples``; from then on the grid is refreshed (``grid_update_fraction`` of its
        cells) every ``grid_update_every`` steps, starting at step ``grid_warmup``.
        """
        if self.grid is None:
            self.warming_up = False
            return
        self.warming_up = step < self.grid_warmup
        if not self.warming_up and (step - self.grid_warmup) % self.grid_update_every == 0:
            self.update_grid(generator, self.grid_update_fraction)

    @torch.no_grad()
    def update_grid(self, generator: torch.Generator | None = None, fraction: float = 1.0) -> None:
        """Refresh the occupancy grid from the current density (no-op without a grid)."""
        if self.grid is not None:
            self.grid.update(self.field.density, self.step_size, generator, fraction)


def build_model(
    model: ModelConfig, sampler: SamplerConfig, scene_bbox: torch.Tensor, channels: int
) -> PolarRadianceModel:
    """The model of a config over a dataset's ``(2, 3)`` scene box (grown by
    ``sampler.box_padding``), for ``channels`` colour channels."""
    return PolarRadianceModel(model, sampler, padded_box(scene_bbox, sampler.box_padding), channels)
