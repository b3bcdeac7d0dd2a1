"""An occupancy grid cannot die silently.

When an update prunes every cell (the density is below the threshold everywhere), every
sample would be dropped from then on: the field would never get a gradient again and training
would go on with the background alone. The model's step hook re-seeds such a grid (all cells
occupied, re-estimated at the next update), says so in one line on stderr and counts it in
its training statistics (so in metrics.json). A model whose density is forced to zero for a
few steps shows it: the guard fires at each update while the density is zero, and no more
once it is back.

Also here: nerfacc's refresh (``sampler.grid_refresh: nerfacc``), whose threshold
min(mean opacity, grid_threshold) keeps the densest cells of a faint field that the fixed
threshold prunes, and whose updates re-estimate the occupied cells besides the random ones.
"""

from __future__ import annotations

import json

import pytest
import torch

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.model.pipeline import build_model
from nesp_s2l2.render.samplers import OccupancyGrid, sample_rays
from nesp_s2l2.train.config import ModelConfig, SamplerConfig, config_from_dict
from nesp_s2l2.train.trainer import Trainer

BOX = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])


def _model():
    sampler = SamplerConfig(
        num_samples=16,
        warmup_samples=8,
        grid_resolution=8,
        grid_warmup=2,
        grid_update_every=2,
        grid_update_fraction=0.5,
    )
    return build_model(ModelConfig(width=16, depth=2, skip=None), sampler, BOX, 1)


def _rays(n: int = 64):
    g = torch.Generator().manual_seed(0)
    o = torch.nn.functional.normalize(torch.randn(n, 3, generator=g), dim=-1) * 4
    d = torch.nn.functional.normalize(-o + 0.3 * torch.randn(n, 3, generator=g), dim=-1)
    return o, d


def test_the_guard_reseeds_a_grid_the_density_emptied_and_says_so(capsys):
    model = _model()
    gen = torch.Generator().manual_seed(1)
    o, d = _rays()
    # Unguarded, a zero density empties the grid for good: no sample is left to train on.
    grid = model.grid
    for _ in range(3):
        grid.update(lambda x: torch.zeros(len(x)), model.step_size, gen)
    assert grid.empty and len(sample_rays(o, d, model.aabb, 16, grid)) == 0
    grid.reseed()  # back to the start: every cell occupied and unestimated
    assert grid.occupied_fraction == 1.0 and bool(torch.isinf(grid.density).all())
    grid.reseeds.zero_()

    model.field.density_bias = -80.0  # σ = softplus(raw − 80) ≈ 1e-35: zero for the grid
    fired = []
    for step in range(8):
        if step == 6:
            model.field.density_bias = 8.0  # the density is back
        model.before_train_step(step, gen)
        fired.append(int(model.train_stats()["grid_reseeds"]))
        if step >= 2:
            assert not model.grid.empty  # never left empty for a step
            _, stats = model(o, d, torch.eye(3).expand(len(o), 3, 3).contiguous(), True, gen)
            assert stats["samples"] > 0  # the field is sampled (and trained) again
    # updates before steps 2, 4, 6: the first two found the grid empty, the third did not
    assert fired == [0, 0, 1, 1, 2, 2, 2, 2]
    assert model.train_stats() == {"occupied_fraction": 1.0, "grid_reseeds": 2}
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and all("occupancy grid pruned every cell" in x for x in lines)
    assert lines[0].startswith("[nesp-train] warning: step 2:") and "re-seed 1" in lines[0]
    assert lines[1].startswith("[nesp-train] warning: step 4:") and "re-seed 2" in lines[1]
    # The count travels with the checkpoint; a checkpoint from before the guard loads as 0.
    state = model.state_dict()
    assert int(state["grid.reseeds"]) == 2
    other = _model()
    other.load_state_dict(state)
    assert other.train_stats()["grid_reseeds"] == 2
    del state["grid.reseeds"]
    other.load_state_dict(state)
    assert other.train_stats()["grid_reseeds"] == 0
    assert not other.guard_empty_grid(0)  # a grid with occupied cells is left alone


def test_a_training_run_reports_the_reseeds_in_metrics(tmp_path, capfd):
    """Through the trainer: a run whose density starts at zero re-seeds its grid at the first
    update, writes one warning line and ``grid_reseeds`` to metrics.json."""
    config = config_from_dict(
        {
            "name": "guard",
            "model": {
                "width": 8,
                "depth": 1,
                "skip": None,
                "view_width": 8,
                "pos_frequencies": 2,
                "dir_frequencies": 1,
                "density_bias": -80.0,
                "background_width": 8,
                "background_depth": 1,
                "background_frequencies": 1,
            },
            "sampler": {
                "num_samples": 8,
                "warmup_samples": 4,
                "grid_resolution": 6,
                "grid_warmup": 1,
                "grid_update_every": 2,
            },
            "train": {
                "steps": 4,
                "batch_rays": 32,
                "max_seconds": None,
                "device": "cpu",
                "threads": 1,
                "checkpoint_every": 0,
                "bare_mlp_every": 0,
                "log_every": 1,
            },
            "eval": {"max_views": 1},
        }
    )
    metrics = Trainer(config, tmp_path / "run", dataset=analytic_scene(size=8)).train()
    assert metrics["grid_reseeds"] >= 1
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["grid_reseeds"] >= 1
    err = capfd.readouterr().err
    assert "[nesp-train] warning: step 1: the occupancy grid pruned every cell" in err


def test_nerfacc_refresh_keeps_the_densest_cells_of_a_faint_field():
    """A field far below the threshold everywhere but denser in one corner: the fixed
    threshold prunes every cell; nerfacc's min(mean opacity, threshold) keeps the cells above
    the mean (the corner) and drops the rest."""

    def faint(x):  # opacity ≪ 0.01 per step everywhere, 10× denser for x > 0.5
        return 1e-3 * (1.0 + 9.0 * (x[:, 0] > 0.5).float())

    fixed = OccupancyGrid(BOX, 8, threshold=0.01)
    nerfacc = OccupancyGrid(BOX, 8, threshold=0.01, refresh="nerfacc")
    for grid in (fixed, nerfacc):
        grid.update(faint, step_size=0.05, generator=torch.Generator().manual_seed(0))
    assert fixed.empty
    assert nerfacc.occupied_fraction == 0.25  # the cells of x > 0.5: 2 of the 8 slabs
    corner = torch.tensor([[0.9, 0.0, 0.0], [0.1, 0.0, 0.0]])
    assert nerfacc.occupied_at(corner).tolist() == [True, False]
    # A dense field: the mean is above the threshold, which then applies as it is.
    dense = OccupancyGrid(BOX, 8, threshold=0.01, refresh="nerfacc")
    dense.update(lambda x: 100.0 * (x[:, 0] > 0.5).float(), 0.05)
    assert dense.occupied_fraction == 0.25
    with pytest.raises(ValueError, match="refresh: expected one of .*got 'all'"):
        OccupancyGrid(BOX, 8, refresh="all")


def test_nerfacc_refresh_reestimates_the_occupied_cells_besides_the_random_ones():
    calls = []

    def density(x):
        calls.append(len(x))
        return 100.0 * (x[:, 0] > 0.5).float()

    grid = OccupancyGrid(BOX, 8, refresh="nerfacc")
    grid.update(density, 0.05)  # the first update estimates every cell
    occupied = int(grid.occupied.sum())
    grid.update(density, 0.05, torch.Generator().manual_seed(0), fraction=0.25)
    assert calls == [512, 128 + occupied] and occupied == 128  # 128 random + the occupied
    plain = OccupancyGrid(BOX, 8)
    calls.clear()
    plain.update(density, 0.05)
    plain.update(density, 0.05, torch.Generator().manual_seed(0), fraction=0.25)
    assert calls == [512, 128]
