"""Training batches: :class:`RayBatcher` draws random rays (and, for a spectral model,
distinct wavelength bands per ray) from a split's rays — the one place a training batch is
made, for colour and (ray, band) training alike.

The rays are a :class:`~nesp_s2l2.data.types.RaySource`: in training a
:class:`~nesp_s2l2.data.rays.SplitRays`, which makes the drawn rays from their views' poses
and reads their targets from the views' images, so a batch costs memory for its B rays only;
a :class:`~nesp_s2l2.data.types.RayBundle` (every ray held) draws the same batches."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from nesp_s2l2.data.types import RaySource

__all__ = ["TrainBatch", "RayBatcher"]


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

    def next_train(self, step: int) -> TrainBatch:
        """The batch of training step ``step`` (the draws come from the generator's state,
        so a resumed run continues the same sequence)."""
        rays, gen = self.rays, self.generator
        device = rays.device
        idx = torch.randint(len(rays), (self.batch_rays,), generator=gen, device=device)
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
