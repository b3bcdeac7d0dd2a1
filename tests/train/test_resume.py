"""Resume is exact: 5 steps, an interruption (Ctrl-C: checkpoint), then 5 resumed steps give the
same model, occupancy grid and optimizer state as 10 uninterrupted steps.

That needs everything that decides the next step restored: the weights, Adam's moments and
step counts, the ray-choice and jitter generator, the grid-update generator and the grid's
buffers (running density, occupied cells). The occupancy grid is on, with a partial refresh
(random cells) at step 5, so a grid or generator left out changes what the resumed steps see.
"""

from __future__ import annotations

import json

import pytest
import torch

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.train.callbacks import Measurement
from nesp_s2l2.train.checkpoints import checkpoint_path, load_checkpoint
from nesp_s2l2.train.config import config_from_dict
from nesp_s2l2.train.trainer import Trainer

CONFIG = {
    "name": "resume",
    "model": {
        "head": "s2l2",
        "pos_frequencies": 4,
        "dir_frequencies": 1,
        "width": 16,
        "depth": 2,
        "skip": 1,
        "view_width": 16,
        "density_bias": 0.0,
        "background_width": 8,
        "background_depth": 1,
        "background_frequencies": 1,
    },
    "sampler": {
        "num_samples": 12,
        "warmup_samples": 6,
        "occupancy": True,
        "grid_resolution": 6,
        "grid_threshold": 0.15,
        "grid_warmup": 2,
        "grid_update_every": 3,  # updates before steps 2, 5 and 8
        "grid_update_fraction": 0.5,
    },
    "train": {
        "steps": 10,
        "batch_rays": 48,
        "lr": 2e-2,
        "lr_final": 2e-3,
        "lr_schedule": "exponential",
        "seed": 5,
        "device": "cpu",
        "max_seconds": None,  # step-based schedule: reproducible across runs
        "eval_every": 0,
        "checkpoint_every": 0,
        "log_every": 1,
        "bare_mlp_every": 0,
    },
    "eval": {"max_views": 1},
}


class _InterruptAt(Measurement):
    """Presses Ctrl-C after training step ``step``."""

    name = "interrupt"

    def __init__(self, step: int) -> None:
        self.step = step

    def on_step(self, trainer: Trainer, samples: int, seconds: float) -> None:
        if trainer.step == self.step:
            raise KeyboardInterrupt


class _Occupancy(Measurement):
    """Records the occupied fraction of the grid after every step."""

    name = "occupancy"

    def __init__(self) -> None:
        self.fractions: list[float] = []

    def on_step(self, trainer: Trainer, samples: int, seconds: float) -> None:
        self.fractions.append(trainer.model.grid.occupied_fraction)


@pytest.fixture(scope="module")
def dataset():
    return analytic_scene(size=8, train_azimuths=4, test_azimuths=(22.0,))


def _adam_state(trainer: Trainer) -> list[torch.Tensor]:
    out = []
    for state in trainer.optimizer.state_dict()["state"].values():
        out += [state["step"].reshape(1).double(), state["exp_avg"], state["exp_avg_sq"]]
    return out


def test_resumed_training_equals_uninterrupted_training(tmp_path, dataset):
    config = config_from_dict(CONFIG, "test_resume")
    occupancy = _Occupancy()
    straight = Trainer(
        config, tmp_path / "straight", dataset, progress=False, measurements=[occupancy]
    )
    straight.train()
    assert straight.step == 10
    # The grid matters: it prunes part of the box from step 2 on, and refreshes change it.
    assert all(f == 1.0 for f in occupancy.fractions[:2])
    fractions = occupancy.fractions
    assert all(0.05 < f < 0.95 for f in fractions[2:]) and fractions[5] != fractions[4], fractions

    # The learning rate decays exponentially from lr to lr_final over train.steps: step k
    # (0-based) runs at lr · (lr_final / lr)^(k / steps).
    log = [json.loads(line) for line in (tmp_path / "straight" / "train_log.jsonl").open()]
    lrs = [r["lr"] for r in log if "lr" in r]
    assert lrs == pytest.approx([2e-2 * 0.1 ** (k / 10) for k in range(10)], rel=1e-12)

    run = tmp_path / "interrupted"
    first = Trainer(config, run, dataset, progress=False, measurements=[_InterruptAt(5)])
    with pytest.raises(KeyboardInterrupt):
        first.train()
    assert load_checkpoint(checkpoint_path(run))["step"] == 5
    resumed = Trainer(config, run, dataset, resume=True, progress=False, measurements=[])
    assert resumed.step == 5
    resumed.train()
    assert resumed.step == 10

    expected, got = straight.model.state_dict(), resumed.model.state_dict()
    assert expected.keys() == got.keys()
    assert {"grid.density", "grid.occupied"} <= set(got)
    for name, value in expected.items():
        if value.dtype == torch.bool:
            assert torch.equal(got[name], value), name
        else:
            torch.testing.assert_close(got[name], value, rtol=0, atol=1e-6, msg=name)
    for a, b in zip(_adam_state(resumed), _adam_state(straight), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-6)
    assert resumed.rays_done == straight.rays_done and resumed.samples == straight.samples
    # ... and the run really moved away from its start (a resume that restarted from step 0
    # with the same seeds would not reach these weights).
    start = Trainer(config, tmp_path / "start", dataset, progress=False, measurements=[])
    moved = max(
        float((expected[k] - v).abs().max())
        for k, v in start.model.state_dict().items()
        if v.is_floating_point() and "grid" not in k
    )
    assert moved > 1e-3
