"""How a run draws its rays: ``train.coarse_to_fine`` (the stage a step trains at, by the
share of its budget, and the checks of the schedule) and ``train.error_sampling`` (the error
tiles a run learns and its checkpoint keeps); and that a run without progress bars scores its
views without one."""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.train.config import config_from_dict
from nesp_s2l2.train.trainer import Trainer
from tests.train.train_helpers import TINY_MODEL


def _trainer(tmp_path, stages, steps=8, resume=False, **train) -> Trainer:
    config = config_from_dict(
        {
            "model": TINY_MODEL,
            "sampler": {"num_samples": 4, "occupancy": False},
            "train": {
                "steps": steps,
                "batch_rays": 16,
                "threads": 1,
                "bare_mlp_every": 0,
                "device": "cpu",
                "checkpoint_every": 0,
                "coarse_to_fine": stages,
                **train,
            },
            "eval": {"max_views": 1},
        },
        "test_coarse_to_fine",
    )
    dataset = analytic_scene(size=8, train_azimuths=2, test_azimuths=(22.0,))
    return Trainer(config, tmp_path, dataset, progress=False, resume=resume)


def test_each_step_draws_at_its_stages_resolution(tmp_path):
    trainer = _trainer(tmp_path, [[4, 0.25], [2, 0.5]])
    drawn = []
    draw = trainer.batcher.next_train

    def recording(step, factor=1):
        drawn.append(factor)
        batch = draw(step, factor)
        assert len(batch) == 16
        return batch

    trainer.batcher.next_train = recording
    trainer.train()
    # progress before step k is k / 8: 4 until it reaches 1/4, 2 until 1/2, then 1
    assert drawn == [4, 4, 2, 2, 1, 1, 1, 1]
    assert sorted(trainer.batcher._downscaled) == [1, 2, 4]
    plain = _trainer(tmp_path / "plain", [])
    assert [plain.resolution_factor()] == [1]


def test_the_schedule_is_checked_where_it_is_read():
    for stages, why in (
        ([[2, 0.2], [4, 0.5]], "descending factors and ascending shares"),
        ([[4, 0.5], [2, 0.5]], "descending factors and ascending shares"),
        ([[1, 0.5]], r"coarse_to_fine\[0\]\[0\]: must be > 1"),
        ([[2, 1.5]], r"coarse_to_fine\[0\]\[1\]: must be < 1"),
    ):
        with pytest.raises(ValueError, match=why):
            config_from_dict({"train": {"coarse_to_fine": stages}})


def test_a_run_learns_its_error_tiles_and_its_checkpoint_keeps_them(tmp_path):
    trainer = _trainer(tmp_path, [[2, 0.5]], error_sampling=0.5, error_tile=2)
    tiles = trainer.batcher.error_tiles
    views = len(trainer.rays.views)  # 8 x 8 each: 16 tiles of 2 x 2
    assert trainer.batcher.error_count == 8 and len(tiles) == 16 * views
    trainer.train()
    seen = ~torch.isnan(tiles.error)
    # only the 4 full-resolution steps taught it, 16 rays each: 64 tiles at most
    assert 1 <= int(seen.sum()) <= 64 and bool((tiles.error[seen] >= 0).all())
    resumed = _trainer(tmp_path, [[2, 0.5]], resume=True, error_sampling=0.5, error_tile=2)
    assert torch.equal(resumed.batcher.error_tiles.error.nan_to_num(-1), tiles.error.nan_to_num(-1))


def test_a_run_without_progress_scores_without_a_render_bar(tmp_path, monkeypatch):
    import nesp_s2l2.train.run_metrics as run_metrics

    asked = []
    evaluate = run_metrics.evaluate_views

    def recording(*args, **kwargs):
        asked.append(kwargs.get("progress", "not passed"))
        return evaluate(*args, **kwargs)

    monkeypatch.setattr(run_metrics, "evaluate_views", recording)
    _trainer(tmp_path, [], steps=2).train()  # progress=False, as nesp-train --no-progress
    assert asked == [False]
    shown = _trainer(tmp_path / "shown", [], steps=2)
    shown.show_progress = True
    shown.train()
    assert asked == [False, None]  # a bar on a terminal only
