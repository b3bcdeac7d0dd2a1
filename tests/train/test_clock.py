"""``train.clock``: the step timer is the wall clock (the default), or with ``process`` this
process's CPU time, which a sleep (a machine busy with other jobs) does not advance."""

from __future__ import annotations

import time

import pytest

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.model import TrainingCallback, TrainingCallbackLocation
from nesp_s2l2.train.callbacks import Measurement
from nesp_s2l2.train.config import config_from_dict
from nesp_s2l2.train.trainer import Trainer

NAP = 0.15  # seconds slept inside each timed step
STEPS = 3


class _SleepInEachStep(Measurement):
    """Sleeps before each step, inside the step's timing."""

    name = "sleep"

    def get_training_callbacks(self, trainer: Trainer) -> list[TrainingCallback]:
        where = (TrainingCallbackLocation.BEFORE_TRAIN_ITERATION,)
        return [TrainingCallback(where, lambda step: time.sleep(NAP))]


def _elapsed(clock: str, tmp_path) -> float:
    config = config_from_dict(
        {
            "model": {"width": 8, "depth": 1, "skip": None, "view_width": 8, "background": False},
            "sampler": {"num_samples": 4, "occupancy": False},
            "train": {
                "steps": STEPS,
                "max_seconds": None,
                "batch_rays": 16,
                "clock": clock,
                "threads": 1,
                "bare_mlp_every": 0,
                "device": "cpu",
                "checkpoint_every": 0,
            },
            "eval": {"max_views": 1},
        },
        "test_clock",
    )
    dataset = analytic_scene(size=4, train_azimuths=2, test_azimuths=(22.0,))
    trainer = Trainer(
        config, tmp_path / clock, dataset, progress=False, measurements=[_SleepInEachStep()]
    )
    trainer.train()
    assert trainer.step == STEPS
    return trainer.elapsed


def test_the_process_clock_counts_cpu_time_not_sleep(tmp_path):
    assert _elapsed("wall", tmp_path) >= STEPS * NAP  # the default: the sleeps count
    assert _elapsed("process", tmp_path) < STEPS * NAP / 2  # CPU time: they do not


def test_the_clock_is_wall_or_process():
    assert config_from_dict({}).train.clock == "wall"
    with pytest.raises(ValueError, match="train.clock"):
        config_from_dict({"train": {"clock": "cpu"}})
