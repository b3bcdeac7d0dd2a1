"""The assembled polarimetric radiance field: sampler → field → compositing → head.

Data flow for a batch of rays (``d`` camera ray directions, ``z = −d`` propagation):

1. :func:`nesp_s2l2.render.sample_rays` — stratified samples in the scene box, minus empty
   occupancy cells (packed); for an unbounded scene (``sampler.contraction``: ``inf`` or
   ``l2``) :func:`nesp_s2l2.render.samplers.sample_rays_unbounded` — samples along the whole
   ray, linear in distance in the box and in disparity outside, the positions contracted;
2. :class:`nesp_s2l2.fields.RadianceField` — density σ and raw head outputs per sample;
3. ``head.composite`` — the compositable quantity (S2L2 values, or Stokes in the head's world
   frame of z) of each sample (``head.linear``), composited with the volume weights in one
   fused pass, with the background field's value at z as each ray's last sample (weight:
   the remaining transmittance);
4. ``head.to_camera`` — Stokes in the rays' Mitsuba camera frames.

A spectral model (``model.spectral``) takes the wavelengths of each ray ``(N, m)`` in nm as
an input and returns one Stokes vector per (ray, wavelength), ``(N, m, 4)``: the wavelength
axis takes the place of the colour channels, and the head works on one channel (S2L2 stays
12 numbers). It remembers the wavelengths it was trained on (``trained_wavelengths_nm``, a
buffer, so checkpoints carry it) and refuses others outside their range unless asked to
extrapolate (:meth:`PolarRadianceModel.check_wavelengths`).

The model also owns its training policy, as nerfstudio's models do: the loss with its
weights (:meth:`PolarRadianceModel.loss`, ``train.loss_weights``), its training callbacks
(:meth:`PolarRadianceModel.get_training_callbacks`, each tagged with where it runs,
:mod:`nesp_s2l2.model.callbacks`: the step hook :meth:`PolarRadianceModel.before_train_step`,
the occupancy grid's own schedule :meth:`OccupancyGrid.update_every_n_steps` as in nerfacc,
and the end of training :meth:`PolarRadianceModel.end_training`) and its training statistics
(:meth:`PolarRadianceModel.train_stats`). The training loop only runs and calls them.

A grid cannot die silently: when an update leaves no cell occupied (every sample would be
dropped, and training would go on with the background alone), the step hook re-seeds it
(every cell occupied and re-estimated at the next update), says so in one line on stderr and
counts it (``grid_reseeds`` in :meth:`PolarRadianceModel.train_stats`, so in metrics.json).
"""

from __future__ import annotations

import sys

import torch
from torch import nn

from nesp_s2l2.data.spectral import check_wavelengths_nm
from nesp_s2l2.fields.encodings import PlaneEncoding
from nesp_s2l2.fields.heads import build_head
from nesp_s2l2.fields.mlp import BackgroundField, RadianceField
from nesp_s2l2.model.callbacks import TrainingCallback, TrainingCallbackLocation
from nesp_s2l2.model.config import ModelConfig, SamplerConfig
from nesp_s2l2.render.samplers import OccupancyGrid, sample_rays, sample_rays_unbounded
from nesp_s2l2.render.volume import distortion, render_weights, transmittance_before

__all__ = ["PolarRadianceModel", "padded_box", "stokes_loss", "build_model"]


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
    per_ray: bool = False,
) -> torch.Tensor:
    """Weighted mean squared error of camera-frame Stokes vectors.

    Args:
        pred, target: ``(N, C, 4)`` Stokes (s0..s3) per ray and colour channel.
        weights: ``(4,)`` weight of each Stokes component.
        mask: optional ``(N, C, 4)`` bool, True where the target was observed; unobserved
            entries carry no loss and no gradient whatever their target value (NaN
            included), and the mean is over observed entries only (0 when there are none).
        per_ray: each ray's own mean over its observed entries, ``(N,)`` (0 for a ray with
            none), instead of the batch's scalar.
    """
    if mask is None:
        sq = (pred - target) ** 2 * weights
        return sq.flatten(1).mean(1) if per_ray else sq.mean()
    if mask.shape != pred.shape or mask.dtype != torch.bool:
        raise ValueError(
            f"mask: expected a bool tensor shaped like pred {tuple(pred.shape)}, got "
            f"{mask.dtype} {tuple(mask.shape)}"
        )
    # where() on the difference, not on the square: its gradient never touches the target
    diff = torch.where(mask, pred - target, torch.zeros((), dtype=pred.dtype, device=pred.device))
    sq = diff**2 * weights
    if per_ray:
        return sq.flatten(1).sum(1) / mask.flatten(1).sum(1).clamp_min(1)
    return sq.sum() / mask.sum().clamp_min(1)


class PolarRadianceModel(nn.Module):
    """Field + background + head + occupancy grid over one scene box.

    Args:
        model: :class:`ModelConfig` (head, sizes).
        sampler: :class:`SamplerConfig`.
        aabb: ``(2, 3)`` scene box used for sampling (already padded).
        channels: colour channels C (1 for a spectral model).
        wavelengths_nm: a spectral model's training wavelengths (nm); None otherwise.
        loss_weights: the loss weight of s0, s1, s2, s3 (default: all 1).
        distortion_weight: the weight of the distortion loss of the rays' weights
            (:func:`nesp_s2l2.render.volume.distortion`, mean over the rays; 0: off).
        plane_tv_weight: the weight of the planes' total variation
            (:meth:`PlaneEncoding.total_variation`; needs ``model.encoding: planes``; 0: off).
    """

    def __init__(
        self,
        model: ModelConfig,
        sampler: SamplerConfig,
        aabb: torch.Tensor,
        channels: int,
        wavelengths_nm: list[float] | None = None,
        loss_weights: list[float] | None = None,
        distortion_weight: float = 0.0,
        plane_tv_weight: float = 0.0,
    ) -> None:
        super().__init__()
        self.spectral = bool(model.spectral)
        if self.spectral:
            if not wavelengths_nm:
                raise ValueError(
                    "model.spectral: the model needs the wavelengths it is trained on (nm)"
                )
            if channels != 1:
                raise ValueError(f"channels: a spectral model has 1 channel, got {channels}")
            wavelengths_nm = check_wavelengths_nm(list(wavelengths_nm), "wavelengths_nm")
        elif wavelengths_nm is not None:
            raise ValueError("wavelengths_nm: only for a spectral model (model.spectral: true)")
        frequencies = model.wavelength_frequencies if self.spectral else None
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
            wavelength_frequencies=frequencies,
            wavelength_in_trunk=bool(model.spectral_trunk) and self.spectral,
            pos_encoding=PlaneEncoding(model.plane_resolutions, model.plane_features)
            if model.encoding == "planes"
            else None,
        )
        self.encoding_lr_scale = model.plane_lr_scale if model.encoding == "planes" else 1.0
        self.background = (
            BackgroundField(
                self.head.num_outputs,
                dir_frequencies=model.background_frequencies,
                width=model.background_width,
                depth=model.background_depth,
                wavelength_frequencies=frequencies,
            )
            if model.background
            else None
        )
        self.register_buffer("aabb", torch.as_tensor(aabb, dtype=torch.float32).clone())
        if self.spectral:
            self.register_buffer(
                "trained_wavelengths_nm", torch.tensor(sorted(wavelengths_nm), dtype=torch.float64)
            )
        self.num_samples = sampler.num_samples
        self.warmup_samples = min(sampler.warmup_samples, sampler.num_samples)
        self.contraction = sampler.contraction
        self.outer_samples = sampler.outer_samples
        self.far = sampler.far
        self.near = sampler.near
        self.warming_up = False  # True: coarse sampling until the grid has been estimated
        self.early_stop_eps = sampler.early_stop_eps
        self.alpha_threshold = sampler.alpha_threshold
        self.grid = (
            OccupancyGrid(
                self.aabb,
                sampler.grid_resolution,
                sampler.grid_threshold,
                sampler.grid_decay,
                warmup_steps=sampler.grid_warmup,
                update_every=sampler.grid_update_every,
                update_fraction=sampler.grid_update_fraction,
                contraction=sampler.contraction,
                outer_step_scale=sampler.num_samples / sampler.outer_samples,
                refresh=sampler.grid_refresh,
            )
            if sampler.occupancy
            else None
        )
        self.channels = channels
        weights = [1.0, 1.0, 1.0, 1.0] if loss_weights is None else [float(w) for w in loss_weights]
        if len(weights) != 4:
            raise ValueError(f"loss_weights: needs 4 weights (s0, s1, s2, s3), got {weights}")
        # not persistent: a run's weights come from its config, not from its checkpoint
        self.register_buffer("loss_weights", torch.tensor(weights), persistent=False)
        if not distortion_weight >= 0 or not plane_tv_weight >= 0:
            raise ValueError(
                f"distortion_weight, plane_tv_weight: must be >= 0, got {distortion_weight}, "
                f"{plane_tv_weight}"
            )
        if plane_tv_weight > 0 and not isinstance(self.field.pos_encoding, PlaneEncoding):
            raise ValueError(
                f"plane_tv_weight: {plane_tv_weight} needs a plane encoding "
                "(model.encoding: planes)"
            )
        self.distortion_weight = float(distortion_weight)
        self.plane_tv_weight = float(plane_tv_weight)

    @property
    def wavelength_range_nm(self) -> tuple[float, float] | None:
        """(shortest, longest) training wavelength of a spectral model, else None."""
        if not self.spectral:
            return None
        w = self.trained_wavelengths_nm
        return float(w[0]), float(w[-1])

    def check_wavelengths(self, wavelengths_nm: list[float], extrapolate: bool = False) -> None:
        """ValueError unless this is a spectral model and every wavelength (nm) lies in its
        trained range (any wavelength with ``extrapolate``); the message names the value."""
        if not self.spectral:
            raise ValueError(
                f"wavelengths {list(wavelengths_nm)}: this model has no wavelength input "
                "(trained with model.spectral: false, one head channel per band)"
            )
        values = check_wavelengths_nm(list(wavelengths_nm), "wavelengths")
        lo, hi = self.wavelength_range_nm
        for v in values:
            if not extrapolate and not lo - 1e-6 <= v <= hi + 1e-6:
                raise ValueError(
                    f"wavelength {v:g} nm is outside the trained range [{lo:g}, {hi:g}] nm; "
                    "pass --extrapolate (eval.extrapolate: true) to render it anyway"
                )

    @property
    def step_size(self) -> float:
        """Typical sampling step in the box: the box diagonal ÷ samples per ray."""
        return float(torch.linalg.vector_norm(self.aabb[1] - self.aabb[0])) / self.num_samples

    def _check_ray_wavelengths(self, wavelengths: torch.Tensor | None, n: int) -> None:
        if not self.spectral:
            if wavelengths is not None:
                raise ValueError("wavelengths: this model has no wavelength input")
            return
        if wavelengths is None or wavelengths.dim() != 2 or wavelengths.shape[0] != n:
            got = None if wavelengths is None else tuple(wavelengths.shape)
            raise ValueError(
                f"wavelengths: a spectral model needs (N, m) = ({n}, m) wavelengths in nm, "
                f"got {got}"
            )

    def render_linear(
        self,
        origins: torch.Tensor,
        directions: torch.Tensor,
        jitter: bool = False,
        generator: torch.Generator | None = None,
        wavelengths: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, dict]:
        """Composited head quantity ``(N, K)`` of rays ``(N, 3)``, and render statistics
        (``samples``: network evaluations, ``opacity`` ``(N,)``; while gradients are on and
        the distortion loss is weighted, ``distortion`` ``(N,)``, each ray's
        :func:`~nesp_s2l2.render.volume.distortion`). A spectral model takes
        ``wavelengths`` ``(N, m)`` nm and returns ``(N, m·K₁)`` (K₁ per wavelength,
        wavelength-major, like colour channels)."""
        n = origins.shape[0]
        self._check_ray_wavelengths(wavelengths, n)
        if self.spectral and self.field.wavelength_in_trunk and wavelengths.shape[1] > 1:
            m = wavelengths.shape[1]  # one (ray, wavelength) pair per traced ray
            out, stats = self.render_linear(
                origins.repeat_interleave(m, 0),
                directions.repeat_interleave(m, 0),
                jitter,
                generator,
                wavelengths.reshape(-1, 1),
            )
            stats["opacity"] = stats["opacity"].reshape(n, m).mean(-1)
            if "distortion" in stats:
                stats["distortion"] = stats["distortion"].reshape(n, m).mean(-1)
            return out.reshape(n, -1), stats
        z = -directions
        count = self.warmup_samples if self.warming_up else self.num_samples
        # the samples' bins on their rays, for the distortion loss: only while it trains
        spans = self.distortion_weight > 0 and torch.is_grad_enabled()
        if self.contraction == "none":
            samples = sample_rays(
                origins, directions, self.aabb, count, self.grid, jitter, generator, spans
            )
        else:  # the outside coarser in the same proportion while warming up
            outer = max(1, round(self.outer_samples * count / self.num_samples))
            samples = sample_rays_unbounded(
                origins,
                directions,
                self.aabb,
                count,
                outer,
                self.far,
                self.contraction,
                self.grid,
                jitter,
                generator,
                near=self.near,
                spans=spans,
            )
        ri = samples.ray_indices
        sample_wl = None if wavelengths is None else wavelengths[ri]
        if self.grid is not None and not self.warming_up and len(samples):
            samples = self._skip_invisible(samples, n, sample_wl)
            ri = samples.ray_indices
            sample_wl = None if wavelengths is None else wavelengths[ri]
        zs = z.index_select(0, ri)
        if sample_wl is None:
            sigma, raw = self.field(samples.normalized, zs)
        else:
            sigma, raw = self.field(samples.normalized, zs, sample_wl)
        weights, trans = render_weights(sigma, samples.deltas, ri, n)
        stats = {"samples": len(samples), "opacity": 1.0 - trans}
        if spans:
            stats["distortion"] = distortion(weights, samples.spans, ri, n)
        if self.background is not None:
            # The background is each ray's last sample, weighted by the light that is left:
            # one packed compositing pass over the M samples and the N background values.
            bg = self.background(z) if wavelengths is None else self.background(z, wavelengths)
            raw = torch.cat((raw, bg))
            zs = torch.cat((zs, z))
            weights = torch.cat((weights, trans))
            ri = torch.cat((ri, torch.arange(n, device=ri.device)))
        # raw (M, outputs), or (M, m, outputs) spectral: composited wavelength-major
        out = self.head.composite(raw, zs, weights, ri, n)
        return out, stats

    def forward(
        self,
        origins: torch.Tensor,
        directions: torch.Tensor,
        camera_frames: torch.Tensor,
        jitter: bool = False,
        generator: torch.Generator | None = None,
        wavelengths: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, dict]:
        """Camera-frame Stokes ``(N, C, 4)`` of rays (origins, directions ``(N, 3)``,
        Mitsuba camera frames ``(N, 3, 3)``), and render statistics. A spectral model takes
        ``wavelengths`` ``(N, m)`` nm and returns ``(N, m, 4)``, one Stokes vector per
        (ray, wavelength)."""
        lin, stats = self.render_linear(origins, directions, jitter, generator, wavelengths)
        stats["linear"] = lin
        if not self.spectral:
            return self.head.to_camera(lin, -directions, camera_frames), stats
        per_wavelength = lin.unflatten(-1, (wavelengths.shape[1], self.head.num_linear))
        stokes = self.head.to_camera(
            per_wavelength, -directions.unsqueeze(-2), camera_frames.unsqueeze(-3)
        )
        return stokes[..., 0, :], stats

    @torch.no_grad()
    def _skip_invisible(self, samples, num_rays: int, wavelengths: torch.Tensor | None = None):
        """nerfacc-style pruning with a density-only pass without gradients: drop samples
        that the light barely reaches (T < early_stop_eps) or that are nearly transparent
        (α < alpha_threshold). ``wavelengths`` ``(M, 1)``: the samples' wavelength, for a
        field with the wavelength in its trunk."""
        if self.early_stop_eps <= 0 and self.alpha_threshold <= 0:
            return samples
        in_trunk = self.spectral and self.field.wavelength_in_trunk
        sigma = self.field.density(samples.normalized, wavelengths[:, 0] if in_trunk else None)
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
        mask: torch.Tensor | None = None,
        stats: dict | None = None,
    ) -> torch.Tensor:
        """The training loss of a batch: :func:`stokes_loss` with the model's
        ``loss_weights`` (shapes there), plus the regularizers the model weights: the rays'
        mean distortion (from ``stats``, the render statistics of ``pred``: needed when
        ``distortion_weight`` > 0) and the planes' total variation."""
        loss = stokes_loss(pred, target, self.loss_weights, mask)
        if self.distortion_weight > 0:
            if stats is None or "distortion" not in stats:
                raise ValueError(
                    "stats: the distortion loss is weighted (distortion_weight "
                    f"{self.distortion_weight}) but the render statistics have no "
                    "'distortion' (render with gradients on and pass forward()'s stats)"
                )
            loss = loss + self.distortion_weight * stats["distortion"].mean()
        if self.plane_tv_weight > 0:
            loss = loss + self.plane_tv_weight * self.field.pos_encoding.total_variation()
        return loss

    def before_train_step(self, step: int, generator: torch.Generator | None = None) -> None:
        """Called before training step ``step`` (0-based): the occupancy grid's schedule
        (:meth:`OccupancyGrid.update_every_n_steps`); coarse ``warmup_samples`` per ray while
        the grid is warming up (every cell counts as occupied then). An update that leaves
        the grid empty is caught here (:meth:`guard_empty_grid`)."""
        if self.grid is None:
            self.warming_up = False
            return
        self.warming_up = self.grid.warming_up(step)
        if self.grid.update_every_n_steps(step, self.grid_density_fn(), self.step_size, generator):
            self.guard_empty_grid(step)

    def guard_empty_grid(self, step: int) -> bool:
        """Re-seed an occupancy grid that has no occupied cell left (:meth:`OccupancyGrid.reseed`:
        all cells occupied again, re-estimated at the next update) with one line on stderr
        (from the first data-parallel rank only); returns whether it did. Without it, every
        sample would be dropped from then on and the field never trained again: only the
        background would."""
        if self.grid is None or not self.grid.empty:
            return False
        self.grid.reseed()
        dist = torch.distributed
        rank0 = not (dist.is_available() and dist.is_initialized()) or dist.get_rank() == 0
        if rank0:
            print(
                f"[nesp-train] warning: step {step}: the occupancy grid pruned every cell (the "
                f"density is below sampler.grid_threshold everywhere); re-seeded it, all cells "
                f"occupied again (re-seed {int(self.grid.reseeds)})",
                file=sys.stderr,
                flush=True,
            )
        return True

    def optimizer_groups(self) -> list[dict]:
        """The parameters in the optimizer's groups: the networks at the run's lr, a learned
        position encoding's (planes) at ``lr_scale`` (``model.plane_lr_scale``) times it; the
        trainer multiplies each group's scheduled lr by its ``lr_scale``."""
        encoding = self.field.encoding_parameters()
        ids = {id(p) for p in encoding}
        networks = [p for p in self.parameters() if id(p) not in ids]
        groups = [{"params": networks, "lr_scale": 1.0}]
        if encoding:
            groups.append({"params": encoding, "lr_scale": self.encoding_lr_scale})
        return groups

    def get_training_callbacks(
        self, generator: torch.Generator | None = None
    ) -> list[TrainingCallback]:
        """The model's training callbacks: :meth:`before_train_step` before each step (grid
        updates drawn from ``generator``), :meth:`end_training` after training."""

        def before_step(step: int) -> None:
            self.before_train_step(step, generator)

        where = TrainingCallbackLocation
        return [
            TrainingCallback((where.BEFORE_TRAIN_ITERATION,), before_step),
            TrainingCallback((where.AFTER_TRAIN,), lambda step: self.end_training()),
        ]

    def end_training(self) -> None:
        """Training is over: full sampling from now on (the grid's warm-up no longer
        applies)."""
        self.warming_up = False

    def train_stats(self) -> dict[str, float]:
        """Training statistics for logs and metrics: ``occupied_fraction`` of the occupancy
        grid (1 without a grid) and ``grid_reseeds``, the times the grid was found empty and
        re-seeded (:meth:`guard_empty_grid`; 0 without a grid)."""
        if self.grid is None:
            return {"occupied_fraction": 1.0, "grid_reseeds": 0}
        return {
            "occupied_fraction": self.grid.occupied_fraction,
            "grid_reseeds": int(self.grid.reseeds),
        }

    def grid_density_fn(self):
        """The density the occupancy grid is estimated from (the field's inputs ``(M, 3)``:
        box coordinates, or contracted ÷ 2 → ``(M,)``); with the wavelength in the trunk, at
        the middle of the trained range."""
        if not (self.spectral and self.field.wavelength_in_trunk):
            return self.field.density
        middle = 0.5 * sum(self.wavelength_range_nm)

        def density(x: torch.Tensor) -> torch.Tensor:
            return self.field.density(x, torch.full(x.shape[:-1], middle, device=x.device))

        return density

    @torch.no_grad()
    def update_grid(self, generator: torch.Generator | None = None, fraction: float = 1.0) -> None:
        """Refresh the occupancy grid from the current density now (no-op without a grid)."""
        if self.grid is not None:
            self.grid.update(self.grid_density_fn(), self.step_size, generator, fraction)


def build_model(
    model: ModelConfig,
    sampler: SamplerConfig,
    scene_bbox: torch.Tensor,
    channels: int,
    wavelengths_nm: list[float] | None = None,
    loss_weights: list[float] | None = None,
    distortion_weight: float = 0.0,
    plane_tv_weight: float = 0.0,
) -> PolarRadianceModel:
    """The model of a config over a dataset's ``(2, 3)`` scene box (grown by
    ``sampler.box_padding``), for ``channels`` colour channels (a spectral model: 1 channel
    and its training ``wavelengths_nm``), with the loss weights of s0..s3 and the
    regularizers' weights (:class:`PolarRadianceModel`)."""
    return PolarRadianceModel(
        model,
        sampler,
        padded_box(scene_bbox, sampler.box_padding),
        channels,
        wavelengths_nm,
        loss_weights,
        distortion_weight,
        plane_tv_weight,
    )
