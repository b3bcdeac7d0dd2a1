"""Error-driven ray draws (:class:`ErrorTiles`, ``train.error_sampling``): which tile a pixel
is in, draws in proportion to the tiles' running errors, and how a batch mixes them with
uniform draws."""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.data.batches import ErrorTiles, RayBatcher
from nesp_s2l2.data.rays import SplitRays
from tests.data.test_split_rays import _views

# _views: sizes (w x h) 12x9, 7x11, 12x9, 5x6, 12x9; tiles of 4 px: 3x3, 2x3, 3x3, 2x2, 3x3


def _tiles(tile: int = 4) -> tuple[ErrorTiles, SplitRays]:
    rays = SplitRays(_views())
    return ErrorTiles(rays.cameras, tile), rays


def test_each_pixel_is_in_the_tile_of_its_row_and_column_blocks():
    tiles, rays = _tiles()
    assert len(tiles) == 9 + 6 + 9 + 4 + 9
    idx = torch.arange(len(rays))
    view, row, col = rays.cameras.locate(idx)
    got = tiles.tile_of(idx)
    across = torch.tensor([3, 2, 3, 2, 3])
    first = torch.tensor([0, 9, 15, 24, 28])
    torch.testing.assert_close(got, first[view] + (row // 4) * across[view] + col // 4)
    # every tile holds at most 16 pixels, the edge tiles fewer: the 5x6 view's corner tile
    # has its last column (1 px) and its last 2 rows
    counts = torch.bincount(got, minlength=len(tiles))
    assert int(counts.max()) == 16 and int(counts.min()) == 2
    assert int(counts.sum()) == len(rays)


def test_draws_follow_the_errors_and_stay_in_their_tiles():
    tiles, rays = _tiles()
    gen = torch.Generator().manual_seed(0)
    before = tiles.tile_of(tiles.draw(6000, gen))  # nothing seen yet: every tile alike
    hist = torch.bincount(before, minlength=len(tiles)).double()
    assert float(hist.min()) > 0.6 * 6000 / len(tiles)
    # tile 4 (view 0, its middle) and tile 23 (view 2, its bottom-right corner: 4 x 1 px)
    pixels = torch.arange(len(rays))
    where = tiles.tile_of(pixels)
    errors = torch.zeros(len(rays))
    errors[where == 4] = 1.0
    errors[where == 23] = 3.0
    tiles.observe(pixels, errors)  # every tile visited: the others at error 0
    drawn = tiles.draw(8000, gen)
    in_tile = tiles.tile_of(drawn)
    assert set(in_tile.tolist()) == {4, 23}
    share = float((in_tile == 23).double().mean())
    assert share == pytest.approx(0.75, abs=0.02)
    # the pixels drawn in a tile are spread over all of it, none outside
    assert set(drawn[in_tile == 4].tolist()) == set(pixels[where == 4].tolist())
    assert set(drawn[in_tile == 23].tolist()) == set(pixels[where == 23].tolist())


def test_a_tile_takes_its_rays_mean_then_blends_half_and_half():
    tiles, rays = _tiles()
    idx = torch.tensor([0, 1, 2, 100])  # three pixels of tile 0, one of another
    tiles.observe(idx, torch.tensor([1.0, 2.0, 3.0, 8.0]))
    t100 = int(tiles.tile_of(torch.tensor([100])))
    assert float(tiles.error[0]) == 2.0 and float(tiles.error[t100]) == 8.0
    tiles.observe(torch.tensor([0]), torch.tensor([6.0]))
    assert float(tiles.error[0]) == 4.0 and float(tiles.error[t100]) == 8.0
    assert int(torch.isnan(tiles.error).sum()) == len(tiles) - 2  # the rest not yet seen
    # unseen tiles count as the largest error seen: drawn as often as the worst one
    gen = torch.Generator().manual_seed(1)
    hist = torch.bincount(tiles.tile_of(tiles.draw(20000, gen)), minlength=len(tiles))
    assert float(hist[0]) / float(hist[t100]) == pytest.approx(0.5, abs=0.2)
    other = ErrorTiles(rays.cameras, 4)
    other.load_state_dict(tiles.state_dict())
    assert torch.equal(other.error.nan_to_num(-1), tiles.error.nan_to_num(-1))
    with pytest.raises(ValueError, match="the saved map is of 4-pixel tiles"):
        ErrorTiles(rays.cameras, 8).load_state_dict(tiles.state_dict())
    with pytest.raises(ValueError, match="tile: must be >= 1 pixel, got 0"):
        ErrorTiles(rays.cameras, 0)


def test_a_batch_draws_its_share_from_the_tiles_and_the_rest_uniformly():
    rays = SplitRays(_views())
    batcher = RayBatcher(rays, 64, torch.Generator().manual_seed(2), error_share=0.25, error_tile=4)
    tiles = batcher.error_tiles
    pixels = torch.arange(len(rays))
    batcher.error_tiles.observe(pixels, (tiles.tile_of(pixels) == 4).double())
    batch = batcher.next_train(0)
    drawn = batcher._last_idx
    assert len(batch) == 64 and len(drawn) == 64
    assert set(tiles.tile_of(drawn[:16]).tolist()) == {4}  # the error share: 16 of 64
    assert len(set(tiles.tile_of(drawn[16:]).tolist())) > 5  # the rest anywhere
    expect = rays.index(drawn)
    assert torch.equal(batch.directions, expect.directions)
    # the losses of the batch's rays go to their tiles; a coarse batch teaches nothing
    batcher.observe(torch.full((64,), 5.0))
    assert float(tiles.error[tiles.tile_of(drawn[:1])]) == pytest.approx((1.0 + 5.0) / 2)
    batcher.next_train(1, factor=2)
    saved = tiles.error.clone()
    batcher.observe(torch.full((64,), 100.0))
    assert torch.equal(tiles.error.nan_to_num(-1), saved.nan_to_num(-1))
    with pytest.raises(ValueError, match=r"error_share: must be in \[0, 1\], got 1.5"):
        RayBatcher(rays, 8, torch.Generator(), error_share=1.5)
