"""The bare-MLP throughput probe: its ratio in closed form for known timings, and an honest
"unavailable" (never a ZeroDivisionError) when no probe window was completed."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest
import torch

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.fields.mlp import RadianceField
from nesp_s2l2.train.config import config_from_dict
from nesp_s2l2.train.throughput import BareMLP, ThroughputProbe
from nesp_s2l2.train.trainer import Trainer


def _trainer(warming_up: bool = False):
    field = RadianceField(12, pos_frequencies=1, dir_frequencies=1, width=8, depth=1, skip=None)
    model = SimpleNamespace(field=field, warming_up=warming_up)
    return SimpleNamespace(model=model, device=torch.device("cpu"))


def test_ratio_is_pipeline_rate_over_bare_rate(monkeypatch):
    # Bare steps take 0.01 s each (2 repeats per timing); the pipeline's steps 0.05 s with
    # 1000 samples. Per window of 4 steps: 4000 samples in 0.2 s against 4000 in 0.04 s.
    calls = []

    def seconds(self, n, repeats=2):
        calls.append((n, repeats))
        return 0.01 * repeats

    monkeypatch.setattr(BareMLP, "seconds", seconds)
    probe = ThroughputProbe(every=4)
    trainer = _trainer()
    for _ in range(9):  # two full windows and one step of a third
        probe.on_step(trainer, 1000, 0.05)
    assert calls == [(1000.0, 2), (1000.0, 2)]  # the bare copy runs the window's mean load
    m = probe.metrics()
    assert m["pipeline_samples_per_second_probed"] == pytest.approx(1000 / 0.05)
    assert m["bare_mlp_samples_per_second"] == pytest.approx(1000 / 0.01)
    assert m["throughput_ratio"] == pytest.approx(0.2)
    # the state travels with checkpoints
    other = ThroughputProbe(every=4)
    other.load_state_dict(probe.state_dict())
    assert other.metrics() == m


def test_no_probe_window_gives_none_with_a_reason():
    probe = ThroughputProbe(every=5)
    trainer = _trainer()
    for _ in range(4):  # one step short of a window
        probe.on_step(trainer, 100, 0.01)
    warm = _trainer(warming_up=True)
    for _ in range(10):  # warm-up steps never count
        probe.on_step(warm, 100, 0.01)
    m = probe.metrics()
    assert m["throughput_ratio"] is None
    assert "no probe window completed" in m["throughput_unavailable"]
    assert "5 training steps" in m["throughput_unavailable"]
    assert probe.bare is None  # nothing was timed
    with pytest.raises(ValueError, match="every"):
        ThroughputProbe(every=0)


def test_a_finished_run_without_a_probe_window_says_why(tmp_path):
    config = config_from_dict(
        {
            "model": {"width": 8, "depth": 1, "skip": None, "view_width": 8, "background": False},
            "sampler": {"num_samples": 4, "occupancy": False},
            "train": {
                "steps": 3,
                "batch_rays": 16,
                "bare_mlp_every": 10,  # longer than the run
                "device": "cpu",
                "eval_every": 0,
                "checkpoint_every": 0,
            },
            "eval": {"max_views": 1},
        },
        "test_throughput",
    )
    dataset = analytic_scene(size=4, train_azimuths=2, test_azimuths=(22.0,))
    metrics = Trainer(config, tmp_path, dataset, progress=False).train()
    written = json.loads((tmp_path / "metrics.json").read_text())
    for m in (metrics, written):
        assert m["throughput_ratio"] is None
        assert "no probe window completed" in m["throughput_unavailable"]
