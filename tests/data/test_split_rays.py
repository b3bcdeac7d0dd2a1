"""Rays made on demand (:class:`SplitRays`): the same bits as the precomputed ones, the same
batches from the same seed, compact masks, and the memory the dataset → batches path takes;
the split at a coarser resolution (:class:`DownscaledRays`) against a smaller camera and an
average pool."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from nesp_s2l2.data.batches import RayBatcher
from nesp_s2l2.data.poses import look_at
from nesp_s2l2.data.rays import (
    DownscaledRays,
    SplitRays,
    intrinsics_vector,
    pixel_directions,
    pixel_rays,
    split_rays,
    view_rays,
)
from nesp_s2l2.data.training_set import (
    as_training_set,
    compact_mask,
    mask_components,
    stack_images,
)
from nesp_s2l2.data.types import Intrinsics, PolarDataset, View

COEFFS = dict(k1=-0.21, k2=0.05, k3=0.004, p1=0.0013, p2=-0.0021)


def _views(channels: int = 3) -> list[View]:
    """Five views of three sizes: centred pinholes, an off-centre one, two distorted ones
    (different lenses), one with a per-pixel mask; Stokes values name their pixel."""
    gen = torch.Generator().manual_seed(5)
    specs = [
        (12, 9, None, False),
        (7, 11, Intrinsics(9.0, 10.5, 3.1, 6.2), True),
        (12, 9, Intrinsics(11.0, 11.0, 6.4, 4.3, **COEFFS), False),
        (5, 6, None, False),
        (12, 9, Intrinsics(10.0, 12.0, 5.5, 4.1, k1=0.08, p2=0.003), False),
    ]
    views = []
    for i, (w, h, intr, masked) in enumerate(specs):
        eye = torch.randn(3, generator=gen, dtype=torch.float64) * 3
        c2w = look_at(eye, torch.zeros(3, dtype=torch.float64), (0.2, -0.1, 1.0))
        stokes = torch.randn(h, w, channels, 4, generator=gen)
        mask = torch.rand(h, w, channels, 4, generator=gen) > 0.3 if masked else None
        views.append(View(f"v{i}", c2w, w, h, 0.9, stokes, intr, mask))
    return views


def _dataset(views: list[View]) -> PolarDataset:
    return PolarDataset(
        "mem", ["R", "G", "B"], {"train": views}, torch.tensor([[-1.0] * 3, [1.0] * 3])
    )


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_on_demand_rays_equal_the_precomputed_ones_bit_for_bit(dtype):
    """Any pixels, in any order and batch size, across views of different sizes, pinholes
    and distorted lenses: the rays, frames, targets and masks are the bits of the
    precomputed bundle (split_rays) at those indices."""
    views = _views()
    dataset = _dataset(views)
    full = split_rays(dataset, "train", dtype)
    lazy = SplitRays.of_split(dataset, "train", dtype)
    assert len(lazy) == len(full) == sum(v.width * v.height for v in views)
    order = torch.randperm(len(full), generator=torch.Generator().manual_seed(0))
    for size in (1, 7, 64, len(full)):
        for start in range(0, len(full), size * 3 + 1):
            idx = order[start : start + size]
            a, b = lazy.index(idx), full.index(idx)
            for key in ("origins", "directions", "camera_frames", "stokes", "mask"):
                assert torch.equal(getattr(a, key), getattr(b, key)), (key, size, start)
                assert getattr(a, key).dtype == getattr(b, key).dtype
    # a slice and the view itself
    tail = lazy.index(slice(len(full) - 30, None))
    assert torch.equal(tail.directions, full.directions[-30:])
    v = views[2]
    start = views[0].width * views[0].height + views[1].width * views[1].height
    one = lazy.index(torch.arange(start, start + v.width * v.height))
    assert torch.equal(one.directions, view_rays(v, dtype).directions)
    grid = pixel_directions(v.c2w, v.width, v.height, v.fov_x, v.intrinsics)
    assert torch.equal(
        one.directions.to(torch.float64).reshape(grid.shape), grid.to(dtype).double()
    )


@pytest.mark.parametrize("masks", ["none", "per_view", "mixed"])
def test_stacked_images_give_the_same_targets_in_one_gather(masks):
    """The training split's images moved into one tensor (stack_images): same values, each
    view's image a slice of it, and the targets and masks drawn from it (one gather, the
    (V, C, 4) table of masks stored once per view, or per view for per-pixel masks) equal
    the precomputed bundle's."""
    views = [
        View(v.name, v.c2w, 5, 5, 0.9, v.stokes[:5, :5].clone(), v.intrinsics) for v in _views()
    ]
    dofp = torch.ones(5, 5, 3, 4, dtype=torch.bool)
    dofp[..., 3] = False
    if masks != "none":
        views[1].mask = dofp[0, 0].clone().expand(5, 5, 3, 4)
        views[3].mask = compact_mask(dofp.clone())
    if masks == "mixed":
        views[4].mask = torch.rand(5, 5, 3, 4, generator=torch.Generator().manual_seed(1)) > 0.5
    before = [v.stokes.clone() for v in views]
    stacked = list(views)
    stack_images(stacked)
    base = stacked[0].stokes.untyped_storage().data_ptr()
    assert all(v.stokes.untyped_storage().data_ptr() == base for v in stacked)
    assert all(torch.equal(v.stokes, b) for v, b in zip(stacked, before, strict=True))
    lazy = SplitRays(stacked)
    assert lazy._stacked is not None
    assert (lazy._mask_table is not None) == (masks == "per_view")
    full = split_rays(_dataset(views), "train")
    idx = torch.randint(len(full), (200,), generator=torch.Generator().manual_seed(2))
    a, b = lazy.index(idx), full.index(idx)
    assert torch.equal(a.stokes, b.stokes)
    assert (a.mask is None and b.mask is None) or torch.equal(a.mask, b.mask)
    assert torch.equal(a.directions, b.directions)


def test_on_demand_rays_keep_the_conventions():
    """Independently of the shared code: the drawn ray of view v, pixel (row, col) projects
    back onto that pixel's centre through the pinhole, starts at the camera centre, and its
    frame has z = −d; targets are that pixel's Stokes vector."""
    view = _views()[1]  # off-centre pinhole, fl_x ≠ fl_y
    rays = SplitRays([view], torch.float64)
    intr = view.camera_intrinsics()
    row, col = 4, 2
    b = rays.index(torch.tensor([row * view.width + col]))
    cam = b.directions[0] @ view.c2w[:3, :3].double()  # (right, up, back)
    u = intr.fl_x * cam[0] / -cam[2] + intr.cx
    v = -intr.fl_y * cam[1] / -cam[2] + intr.cy
    assert u == pytest.approx(col + 0.5, abs=1e-9) and v == pytest.approx(row + 0.5, abs=1e-9)
    assert torch.equal(b.origins[0], view.c2w[:3, 3].double())
    torch.testing.assert_close(b.camera_frames[0, :, 2], -b.directions[0], atol=1e-12, rtol=0)
    assert torch.equal(b.stokes[0], view.stokes[row, col].double())


def test_batches_repeat_with_the_seed_and_equal_the_precomputed_bundles():
    views = _views()
    dataset = _dataset(views)
    full, lazy = split_rays(dataset, "train"), SplitRays.of_split(dataset, "train")

    def batches(rays, seed: int, **bands) -> list:
        batcher = RayBatcher(rays, 50, torch.Generator().manual_seed(seed), **bands)
        return [batcher.next_train(step) for step in range(4)]

    def same(xs, ys) -> bool:
        keys = ("origins", "directions", "camera_frames", "target", "mask", "wavelengths")
        return all(
            (getattr(x, k) is None and getattr(y, k) is None)
            or torch.equal(getattr(x, k), getattr(y, k))
            for x, y in zip(xs, ys, strict=True)
            for k in keys
        )

    assert same(batches(lazy, 3), batches(lazy, 3))
    assert same(batches(lazy, 3), batches(full, 3))
    assert not same(batches(lazy, 3), batches(lazy, 4))
    bands = dict(band_channels=[2, 0], band_nm=[600.0, 500.0], bands_per_ray=1)
    assert same(batches(lazy, 3, **bands), batches(full, 3, **bands))


def test_split_rays_refuse_what_they_cannot_give():
    views = _views()
    lazy = SplitRays(views, name="train")
    n = len(lazy)
    with pytest.raises(IndexError, match=rf"split 'train': ray indices must be in \[0, {n}\)"):
        lazy.index(torch.tensor([0, n]))
    with pytest.raises(ValueError, match=r"split 'x': its views have \[1, 3\] colour channels"):
        SplitRays([views[0], _views(channels=1)[1]], name="x")
    with pytest.raises(ValueError, match="split 'val' has no images to train on"):
        bare = [View("b", v.c2w, v.width, v.height, v.fov_x) for v in views]
        RayBatcher(SplitRays(bare), 4, torch.Generator(), split="val")
    with pytest.raises(ValueError, match="split: 'test' not in the dataset"):
        SplitRays.of_split(_dataset(views), "test")
    with pytest.raises(ValueError, match="fov_x: must be in"):
        SplitRays([View("f", views[0].c2w, 4, 4, 4.0)])
    masked = [
        View(
            v.name,
            v.c2w,
            v.width,
            v.height,
            v.fov_x,
            v.stokes,
            v.intrinsics,
            torch.zeros(v.stokes.shape, dtype=torch.bool),
        )
        for v in views
    ]
    eye, intr = torch.eye(4, dtype=torch.float64), intrinsics_vector(Intrinsics(9.0, 9.0, 4, 4))
    three = torch.zeros(3, dtype=torch.float64)
    with pytest.raises(
        ValueError, match=r"rows, cols: expected two \(N,\) tensors, got \(3,\), \(2,\)"
    ):
        pixel_rays(eye, intr, three, three[:2])
    with pytest.raises(ValueError, match=r"c2w: expected \(4, 4\) or \(3, 4, 4\), got \(2, 4, 4\)"):
        pixel_rays(eye.expand(2, 4, 4), intr, three, three)
    with pytest.raises(ValueError, match=r"intrinsics: expected \(9,\) or \(3, 9\), got \(8,\)"):
        pixel_rays(eye, intr[:8], three, three)
    with pytest.raises(ValueError, match="every target entry is masked"):
        RayBatcher(SplitRays(masked), 4, torch.Generator())


def test_masks_the_same_at_every_pixel_are_stored_once():
    """A DoFP capture's mask (all but s3) is one (C, 4) row; a per-pixel mask is kept; the
    training set's values are unchanged and the batches' masks are the same."""
    h, w = 6, 5
    stokes = torch.randn(h, w, 3, 4)
    dofp = torch.ones(h, w, 3, 4, dtype=torch.bool)
    dofp[..., 3] = False
    per_pixel = dofp.clone()
    per_pixel[2, 3] = False  # a saturated pixel
    c2w = look_at(
        torch.tensor([3.0, 0.0, 0.0], dtype=torch.float64), torch.zeros(3, dtype=torch.float64)
    )
    splits = {
        "train": [
            View("a", c2w, w, h, 0.8, stokes, None, dofp.clone()),
            View("b", c2w, w, h, 0.8, stokes, None, per_pixel.clone()),
        ],
        "test": [View("t", c2w, w, h, 0.8, stokes)],
    }
    ds = as_training_set(PolarDataset("m", ["R", "G", "B"], splits, torch.zeros(2, 3)))
    a, b = ds.splits["train"]
    (t,) = ds.splits["test"]
    assert a.mask.stride()[:2] == (0, 0) and torch.equal(a.mask, dofp)
    assert b.mask.is_contiguous() and torch.equal(b.mask, per_pixel)
    assert t.mask.stride()[:2] == (0, 0) and torch.equal(t.mask, dofp)  # s3: never trained on
    assert compact_mask(a.mask) is a.mask and compact_mask(b.mask) is b.mask
    bare = mask_components(
        View("n", c2w, w, h, 0.8, stokes), torch.tensor([True, True, True, False])
    )
    assert bare.mask.stride()[:2] == (0, 0) and torch.equal(bare.mask, dofp)
    idx = torch.arange(2 * h * w)
    lazy = SplitRays(ds.splits["train"]).index(idx).mask
    assert torch.equal(lazy, torch.cat((dofp, per_pixel)).reshape(-1, 3, 4))


def _high_water() -> int:
    """Bytes: this process's peak RSS since the last :func:`_reset_high_water` (VmHWM)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise OSError("no VmHWM in /proc/self/status")


def _reset_high_water() -> None:
    """Reset VmHWM to the current RSS (Linux's /proc/self/clear_refs, "5")."""
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def test_the_dataset_to_batches_path_holds_no_copy_of_the_images():
    """20 views × 256² × 3 channels (63 MB of float32 Stokes, 16 MB of DoFP masks): the peak
    memory (RSS) of as_training_set → SplitRays → RayBatcher → 10 batches of 4096 rays grows
    by at most a quarter of the image bytes + 48 MB (one precomputed copy of the rays and
    targets, as split_rays makes, would be 3.5× the image bytes; any copy of the images
    would be more than the bound)."""
    try:
        _reset_high_water()
        _high_water()
    except OSError as exc:
        pytest.skip(f"needs Linux's /proc/self/clear_refs and VmHWM to measure peak RSS: {exc}")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # on shared cores, a second thread only waits for the first
    try:
        _dataset_to_batches(grows_by_at_most=0.25, overhead_mib=48)
    finally:
        torch.set_num_threads(threads)


def _dataset_to_batches(grows_by_at_most: float, overhead_mib: float) -> None:
    views, h, w, c = 20, 256, 256, 3
    x = torch.linspace(0, 1, w)[None, :, None]
    y = torch.linspace(0, 1, h)[:, None, None]
    train = []
    for i in range(views):
        az = 2 * math.pi * i / views
        eye = torch.tensor([3 * math.cos(az), 3 * math.sin(az), 0.4], dtype=torch.float64)
        stokes = torch.empty(h, w, c, 4)
        stokes[..., 0] = 0.5 + 0.3 * torch.sin(5 * x + i) * y
        stokes[..., 1:3] = 0.1
        stokes[..., 3] = 0.0
        mask = torch.ones(h, w, c, 4, dtype=torch.bool)
        mask[..., 3] = False  # a DoFP capture: no s3
        c2w = look_at(eye, torch.zeros(3, dtype=torch.float64))
        train.append(View(f"v{i}", c2w, w, h, 0.7, stokes, None, mask))
    ds = PolarDataset("mem", ["R", "G", "B"], {"train": train}, torch.zeros(2, 3))
    image_bytes = sum(v.stokes.numel() * v.stokes.element_size() for v in train)
    del train, stokes, mask
    _reset_high_water()
    before = _high_water()
    ds = as_training_set(ds)
    rays = SplitRays.of_split(ds, "train")
    batcher = RayBatcher(rays, 4096, torch.Generator().manual_seed(0))
    for step in range(10):
        batch = batcher.next_train(step)
    grown = _high_water() - before
    assert len(rays) == views * h * w and batch.target.shape == (4096, 3, 4)
    bound = grows_by_at_most * image_bytes + overhead_mib * 2**20
    assert grown <= bound, f"grew {grown / 2**20:.1f} MiB, bound {bound / 2**20:.1f} MiB"


@pytest.mark.parametrize("factor", [2, 3])
def test_downscaled_rays_are_a_smaller_cameras_rays_through_box_filtered_images(factor):
    """At 1/f, a view's block (r, c) is pixel (r, c) of the same camera with f-times smaller
    intrinsics (focal lengths and principal point ÷ f, the lens unchanged: the normalized
    coordinates of the block centre f·(c + ½) are those of the small pixel's c + ½), and its
    target is the f × f average pool of the image, observed where the whole block is."""
    views = _views()
    coarse = DownscaledRays(SplitRays(views, torch.float64), factor)
    got = coarse.index(slice(None))
    start = 0
    for v in views:
        h, w = v.height // factor, v.width // factor
        i = v.camera_intrinsics()
        small = View(
            v.name,
            v.c2w,
            w,
            h,
            0.9,
            None,
            dataclasses.replace(
                i, fl_x=i.fl_x / factor, fl_y=i.fl_y / factor, cx=i.cx / factor, cy=i.cy / factor
            ),
        )
        ref = view_rays(small, torch.float64)
        part = slice(start, start + h * w)
        start += h * w
        for a, b in ((got.origins, ref.origins), (got.directions, ref.directions)):
            torch.testing.assert_close(a[part], b, rtol=0, atol=1e-12)
        torch.testing.assert_close(got.camera_frames[part], ref.camera_frames, rtol=0, atol=1e-12)
        image = v.stokes.double().flatten(2).permute(2, 0, 1)  # (C·4, H, W)
        pooled = torch.nn.functional.avg_pool2d(image, factor).permute(1, 2, 0)
        expect = pooled.reshape(h * w, -1, 4)
        if v.mask is None:
            torch.testing.assert_close(got.stokes[part], expect.to(got.stokes.dtype))
            assert got.mask is None or bool(got.mask[part].all())
        else:
            m = v.mask.flatten(2).permute(2, 0, 1).double()
            whole = -torch.nn.functional.max_pool2d(-m, factor)  # 1 where all f² are observed
            block_mask = whole.permute(1, 2, 0).reshape(h * w, -1, 4) > 0.5
            assert torch.equal(got.mask[part], block_mask) and bool(block_mask.any())
            torch.testing.assert_close(got.stokes[part][block_mask], expect[block_mask])
    assert start == len(coarse)
    one = DownscaledRays(SplitRays(views, torch.float64), 1).index(torch.arange(20))
    full = SplitRays(views, torch.float64).index(torch.arange(20))
    assert torch.equal(one.directions, full.directions) and torch.equal(one.stokes, full.stokes)
    with pytest.raises(ValueError, match="factor: 6 is more than the smallest view's 5x6 pixels"):
        DownscaledRays(SplitRays(views), 6)
    with pytest.raises(IndexError, match=r"at 1/2: block indices must be in \[0, "):
        DownscaledRays(SplitRays(views), 2).index(torch.tensor([10**6]))


def test_batches_at_a_coarser_resolution_come_from_the_downscaled_rays():
    views = _views()
    rays = SplitRays(views)
    batcher = RayBatcher(rays, 64, torch.Generator().manual_seed(3))
    batch = batcher.next_train(0, factor=2)
    coarse = DownscaledRays(rays, 2)
    idx = torch.randint(len(coarse), (64,), generator=torch.Generator().manual_seed(3))
    expect = coarse.index(idx)
    assert torch.equal(batch.directions, expect.directions)
    assert torch.equal(batch.target, expect.stokes)
    assert batcher.source(2) is batcher.source(2)  # made once
    bundle = RayBatcher(split_rays(_dataset(views), "train"), 8, torch.Generator())
    with pytest.raises(ValueError, match="factor 2: coarse-to-fine draws need the split's"):
        bundle.next_train(0, factor=2)
