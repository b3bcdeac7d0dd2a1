"""Training batches: :class:`RayBatcher` draws random rays (and, for a spectral model,
distinct wavelength bands per ray) from a split's rays — the one place a training batch is
made, for colour and (ray, band) training alike. It draws them uniformly, at full resolution or
a coarser one (coarse-to-fine), or a share of them where the error is (:class:`ErrorTiles`).

The rays are a :class:`~nesp_s2l2.data.types.RaySource`: in training a
:class:`~nesp_s2l2.data.rays.SplitRays`, which makes the drawn rays from their views' poses
and reads their targets from the views' images, so a batch costs memory for its B rays only;
a :class:`~nesp_s2l2.data.types.RayBundle` (every ray held) draws the same batches."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from nesp_s2l2.data.rays import (
    CameraTable,
    DownscaledRays,
    SplitRays,
    grid_offsets,
    locate_in_grids,
)
from nesp_s2l2.data.types import RaySource

__all__ = ["TrainBatch", "RayBatcher", "ErrorTiles"]


@dataclass
class TrainBatch:
    """One training batch of B rays.

    Attributes:
        origins, directions: ``(B, 3)`` world rays.
        camera_frames: ``(B, 3, 3)`` Mitsuba camera frames.
        target: ``(B, C, 4)`` Stokes targets (C colour channels, or m bands per ray).
        mask: ``(B, C, 4)`` bool, True where observed; None when everything is.
        wavelengths: ``(B, m)`` nm of each target band (spectral batches); None otherwise.
    """

    origins: torch.Tensor
    directions: torch.Tensor
    camera_frames: torch.Tensor
    target: torch.Tensor
    mask: torch.Tensor | None
    wavelengths: torch.Tensor | None

    def __len__(self) -> int:
        return int(self.origins.shape[0])


class ErrorTiles:
    """A running training error over tiles of ``tile`` × ``tile`` pixels of every view (the
    last row and column of tiles may be smaller), to draw rays where the field is worst.

    Each tile's error is the mean loss of the training rays that last fell in it, blended
    half and half with its previous value (:meth:`observe`); a tile no ray has visited yet
    counts as the largest error seen (all tiles alike before the first). :meth:`draw` picks
    tiles with probability ∝ that error and a uniform pixel in each.

    Args:
        cameras: the split's cameras (flat pixel indices as :class:`~nesp_s2l2.data.rays.
            SplitRays`).
        tile: the tile's side in pixels.
    """

    def __init__(self, cameras: CameraTable, tile: int) -> None:
        if tile < 1:
            raise ValueError(f"tile: must be >= 1 pixel, got {tile}")
        self.cameras, self.tile = cameras.to("cpu"), int(tile)
        sizes = self.cameras.sizes
        self.tiles = torch.div(sizes + self.tile - 1, self.tile, rounding_mode="floor")  # (V, 2)
        self.offsets = grid_offsets(self.tiles)  # (V + 1,)
        self.error = torch.full((int(self.offsets[-1]),), float("nan"), dtype=torch.float64)

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def tile_of(self, idx: torch.Tensor) -> torch.Tensor:
        """``(N,)`` flat pixel indices → ``(N,)`` int64 tile indices."""
        view, row, col = self.cameras.locate(idx.cpu())
        t = self.tile
        return self.offsets[view] + (row // t) * self.tiles[view, 1] + col // t

    def draw(self, count: int, generator: torch.Generator) -> torch.Tensor:
        """``(count,)`` flat pixel indices: tiles drawn ∝ their error (with replacement), a
        uniform pixel in each (drawn on the generator's device, returned on the CPU)."""
        seen = self.error[~torch.isnan(self.error)]
        fill = float(seen.max()) if seen.numel() else 1.0
        weights = self.error.nan_to_num(nan=fill).clamp_min(0.0)
        if not float(weights.sum()) > 0:
            weights = torch.ones_like(weights)
        device = generator.device
        tile = torch.multinomial(weights.to(device), count, True, generator=generator).cpu()
        u = torch.rand(count, 2, generator=generator, device=device).double().cpu()
        view, ty, tx = locate_in_grids(self.offsets, self.tiles, tile)
        h, w = self.cameras.sizes[view].unbind(-1)
        r0, c0 = ty * self.tile, tx * self.tile
        rows = r0 + (u[:, 0] * (h - r0).clamp_max(self.tile)).long()
        cols = c0 + (u[:, 1] * (w - c0).clamp_max(self.tile)).long()
        return self.cameras.offsets[view] + rows * w + cols

    def observe(self, idx: torch.Tensor, errors: torch.Tensor) -> None:
        """The training rays at flat pixel indices ``idx`` ``(N,)`` had losses ``errors``
        ``(N,)``: each tile they fell in takes the mean of its rays' losses, blended half and
        half with its previous value (taken as is on a first visit)."""
        tiles = self.tile_of(idx)
        errors = errors.detach().double().cpu()
        total = torch.zeros_like(self.error).index_add_(0, tiles, errors)
        hits = torch.bincount(tiles, minlength=len(self)).double()
        visited = hits > 0
        mean = total[visited] / hits[visited]
        old = self.error[visited]
        self.error[visited] = torch.where(torch.isnan(old), mean, 0.5 * (old + mean))

    def state_dict(self) -> dict:
        return {"tile": self.tile, "error": self.error.clone()}

    def load_state_dict(self, state: dict) -> None:
        if int(state["tile"]) != self.tile or state["error"].shape != self.error.shape:
            raise ValueError(
                f"error tiles: the saved map is of {int(state['tile'])}-pixel tiles over "
                f"{tuple(state['error'].shape)}, this run's of {self.tile} over "
                f"{tuple(self.error.shape)}"
            )
        self.error = state["error"].clone().double().cpu()


class RayBatcher:
    """Random batches of ``batch_rays`` rays from ``rays``, drawn with ``generator``: each
    batch draws B flat ray indices (``torch.randint(len(rays), (B,))``), so the same seed
    gives the same batches from a :class:`~nesp_s2l2.data.rays.SplitRays` as from the
    :func:`~nesp_s2l2.data.rays.split_rays` bundle of the same views.

    Args:
        rays: the training split's rays (with targets).
        batch_rays: rays per batch.
        generator: the random generator of the draws (the model's jitter may share it: the
            draws then interleave with the renders in a fixed order).
        band_channels: spectral batches: the dataset channel of each of the k training bands.
        band_nm: spectral batches: the wavelength (nm) of each training band.
        bands_per_ray: spectral batches: distinct training bands drawn per ray.
        split: the split's name, for error messages.
        error_share: the share of each full-resolution batch drawn from the error tiles
            (:class:`ErrorTiles`, updated by :meth:`observe`), the rest uniformly; 0: all
            uniform. The loss is not reweighted: such batches lean towards the worst tiles.
        error_tile: the error tiles' side in pixels.
    """

    def __init__(
        self,
        rays: RaySource,
        batch_rays: int,
        generator: torch.Generator,
        band_channels: list[int] | None = None,
        band_nm: list[float] | None = None,
        bands_per_ray: int = 1,
        split: str = "train",
        error_share: float = 0.0,
        error_tile: int = 16,
    ) -> None:
        if not rays.has_targets:
            raise ValueError(f"split {split!r} has no images to train on")
        if not rays.any_observed():
            raise ValueError(f"split {split!r}: every target entry is masked (not observed)")
        if (band_channels is None) != (band_nm is None):
            raise ValueError("RayBatcher: band_channels and band_nm come together")
        device = rays.device
        self.rays = rays
        self.batch_rays = max(1, int(batch_rays))
        self.generator = generator
        self.band_channels = (
            None if band_channels is None else torch.tensor(band_channels, device=device)
        )
        self.band_nm = None if band_nm is None else torch.tensor(band_nm, device=device)
        self.bands_per_ray = bands_per_ray
        self.split = split
        self._downscaled: dict[int, RaySource] = {1: rays}
        if not 0.0 <= error_share <= 1.0:
            raise ValueError(f"error_share: must be in [0, 1], got {error_share}")
        self.error_tiles: ErrorTiles | None = None
        self.error_count = round(error_share * self.batch_rays)
        if self.error_count:
            if not isinstance(rays, SplitRays):
                raise ValueError(
                    f"error_share {error_share}: error-driven draws need the split's views "
                    f"(SplitRays), split {split!r} is a {type(rays).__name__}"
                )
            self.error_tiles = ErrorTiles(rays.cameras, error_tile)
        self._last_idx: torch.Tensor | None = None  # the last full-resolution batch's pixels

    def source(self, factor: int = 1) -> RaySource:
        """The rays drawn at 1/``factor`` of the resolution: the split's own (1), or its
        :class:`~nesp_s2l2.data.rays.DownscaledRays` (made once per factor; needs a
        :class:`~nesp_s2l2.data.rays.SplitRays`)."""
        if factor not in self._downscaled:
            if not isinstance(self.rays, SplitRays):
                raise ValueError(
                    f"factor {factor}: coarse-to-fine draws need the split's views "
                    f"(SplitRays), split {self.split!r} is a {type(self.rays).__name__}"
                )
            self._downscaled[factor] = DownscaledRays(self.rays, factor)
        return self._downscaled[factor]

    def next_train(self, step: int, factor: int = 1) -> TrainBatch:
        """The batch of training step ``step``, at 1/``factor`` of the resolution
        (:meth:`source`; the draws come from the generator's state, so a resumed run
        continues the same sequence)."""
        rays, gen = self.source(factor), self.generator
        device = rays.device
        by_error = self.error_count if factor == 1 and self.error_tiles is not None else 0
        idx = torch.randint(len(rays), (self.batch_rays - by_error,), generator=gen, device=device)
        if by_error:
            idx = torch.cat((self.error_tiles.draw(by_error, gen).to(device), idx))
        self._last_idx = idx if factor == 1 else None
        picked = rays.index(idx)
        target, mask, wavelengths = picked.stokes, picked.mask, None
        if self.band_channels is not None:  # bands_per_ray distinct training bands per ray
            k = len(self.band_channels)
            m = min(self.bands_per_ray, k)
            pick = torch.rand(self.batch_rays, k, generator=gen, device=device)
            pick = pick.argsort(dim=-1)[:, :m]  # (B, m) indices into the training bands
            channel = self.band_channels[pick].unsqueeze(-1).expand(-1, -1, 4)
            target = target.gather(1, channel)
            if mask is not None:
                mask = mask.gather(1, channel)
            wavelengths = self.band_nm[pick]
        return TrainBatch(
            picked.origins, picked.directions, picked.camera_frames, target, mask, wavelengths
        )

    def observe(self, errors: torch.Tensor) -> None:
        """The losses ``(B,)`` of the rays of the last batch (:meth:`next_train`): the error
        tiles learn them (no-op without error-driven draws, or after a coarse batch)."""
        if self.error_tiles is not None and self._last_idx is not None:
            self.error_tiles.observe(self._last_idx, errors)
