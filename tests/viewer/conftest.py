"""Two small trained runs (S2L2 and Duff heads) on the analytic scene, whose level test
cameras see the horizon, so the Duff plane (the Duff head's seam) crosses their images."""

from __future__ import annotations

import pytest

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.train.config import config_from_dict
from nesp_s2l2.train.runs import load_run
from nesp_s2l2.train.trainer import Trainer
from nesp_s2l2.viewer.panels import ViewerRun

TINY = {
    "name": "viewer_test",
    "model": {
        "head": "s2l2",
        "pos_frequencies": 4,
        "dir_frequencies": 2,
        "width": 32,
        "depth": 2,
        "skip": 1,
        "view_width": 32,
        "background_width": 16,
        "background_depth": 1,
    },
    "sampler": {"num_samples": 16, "warmup_samples": 8, "occupancy": False},
    "train": {
        "steps": 40,
        "batch_rays": 256,
        "lr": 1e-2,
        "lr_final": 2e-3,
        "seed": 0,
        "device": "cpu",
        "eval_every": 0,
        "checkpoint_every": 0,
        "log_every": 10,
        "bare_mlp_every": 0,
    },
    "eval": {"max_views": 1, "chunk": 4096},
}


def tiny_config(head: str):
    values = {**TINY, "model": {**TINY["model"], "head": head}}
    return config_from_dict(values, f"viewer test ({head})")


@pytest.fixture(scope="session")
def scene():
    """16×16 analytic views: train ring at elevations 0°, ±15°; level test cameras."""
    return analytic_scene(size=16, train_azimuths=8, test_azimuths=(22.0, 113.0))


@pytest.fixture(scope="session")
def trained_runs(tmp_path_factory, scene) -> list[ViewerRun]:
    """The two runs as nesp-view loads them (:func:`load_run`), S2L2 first."""
    root = tmp_path_factory.mktemp("viewer_runs")
    runs = []
    for head in ("s2l2", "duff"):
        Trainer(tiny_config(head), root / head, dataset=scene, progress=False).train()
        _, model, dataset = load_run(root / head, "cpu", scene)
        runs.append(ViewerRun(head, model, dataset))
    return runs
