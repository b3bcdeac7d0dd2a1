"""RayBatcher: one batch maker for colour and (ray, band) training."""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.data.batches import RayBatcher
from nesp_s2l2.data.types import RayBundle


def _rays(n: int = 50, channels: int = 4) -> RayBundle:
    """Rays whose target says which ray and channel it is: stokes[i, c] = (i, c, 10c, 0)."""
    i = torch.arange(n, dtype=torch.float32)[:, None].expand(n, channels)
    c = torch.arange(channels, dtype=torch.float32)[None, :].expand(n, channels)
    stokes = torch.stack((i, c, 10 * c, torch.zeros_like(i)), dim=-1)
    return RayBundle(
        origins=torch.randn(n, 3),
        directions=torch.nn.functional.normalize(torch.randn(n, 3), dim=-1),
        camera_frames=torch.eye(3).expand(n, 3, 3).clone(),
        stokes=stokes,
    )


def test_colour_batches_are_the_drawn_rays_and_repeat_with_the_seed():
    rays = _rays()
    a = RayBatcher(rays, 16, torch.Generator().manual_seed(1)).next_train(0)
    b = RayBatcher(rays, 16, torch.Generator().manual_seed(1)).next_train(0)
    assert len(a) == 16 and a.wavelengths is None and a.mask is None
    idx = a.target[:, 0, 0].long()  # the ray each row came from
    torch.testing.assert_close(a.origins, rays.origins[idx])
    torch.testing.assert_close(a.camera_frames, rays.camera_frames[idx])
    torch.testing.assert_close(a.target, rays.stokes[idx])
    torch.testing.assert_close(a.target, b.target)


def test_spectral_batches_pair_each_target_with_its_band_and_draw_distinct_bands():
    """Dataset channels 3, 1, 2 hold the training bands 700, 500, 600 nm: every (ray, band)
    pair's target is that band's channel, and the m bands of a ray are distinct."""
    rays = _rays()
    batcher = RayBatcher(
        rays,
        40,
        torch.Generator().manual_seed(2),
        band_channels=[3, 1, 2],
        band_nm=[700.0, 500.0, 600.0],
        bands_per_ray=2,
    )
    batch = batcher.next_train(0)
    assert batch.target.shape == (40, 2, 4) and batch.wavelengths.shape == (40, 2)
    channel = batch.target[..., 1].long()
    nm_of_channel = {3: 700.0, 1: 500.0, 2: 600.0}
    assert all(
        nm_of_channel[int(c)] == float(w)
        for c, w in zip(channel.flatten(), batch.wavelengths.flatten(), strict=True)
    )
    assert bool((channel[:, 0] != channel[:, 1]).all())
    assert set(channel.flatten().tolist()) == {1, 2, 3}  # channel 0 is not a training band


def test_refuses_rays_it_cannot_train_on():
    rays = _rays()
    with pytest.raises(ValueError, match="split 'val' has no images to train on"):
        RayBatcher(
            RayBundle(rays.origins, rays.directions, rays.camera_frames),
            4,
            torch.Generator(),
            split="val",
        )
    masked = RayBundle(
        rays.origins,
        rays.directions,
        rays.camera_frames,
        rays.stokes,
        mask=torch.zeros_like(rays.stokes, dtype=torch.bool),
    )
    with pytest.raises(ValueError, match="every target entry is masked"):
        RayBatcher(masked, 4, torch.Generator())
