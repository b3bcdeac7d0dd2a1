"""The study runner: plan → reuse-or-train → collect, in this process (the subprocess path is
covered end to end by the seam demo's test)."""

from __future__ import annotations

from pathlib import Path

import pytest

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.experiments.study import PlannedRun, run_study, runs_to_train

FAST = [
    "train.max_seconds=null",
    "train.batch_rays=32",
    "train.steps=3",
    "train.checkpoint_every=0",
    "train.bare_mlp_every=0",
    "train.eval_every=0",
    "train.threads=1",
    "sampler.num_samples=8",
    "sampler.occupancy=false",
    "model.width=8",
    "model.skip=null",
    "model.depth=1",
    "model.view_width=8",
    "model.background_width=8",
    "eval.max_views=1",
]
CONFIG = Path(__file__).resolve().parents[2] / "configs/experiments/demo.yaml"


@pytest.fixture(scope="module")
def scene():
    return analytic_scene(size=6)


def _plan(tmp_path, scene):
    return [
        PlannedRun(head, CONFIG, tmp_path / head, [*FAST, f"model.head={head}"], scene)
        for head in ("s2l2", "duff")
    ]


@pytest.mark.slow
def test_runs_train_once_then_are_reused_and_a_changed_run_trains_again(tmp_path, scene):
    seen = []
    first = run_study(
        _plan(tmp_path, scene), progress=False, on_run=lambda p, _: seen.append(p.name)
    )
    assert seen == ["s2l2", "duff"]  # in plan order, each as soon as it is done
    assert [r.reused for r in first.values()] == [False, False]
    for head, run in first.items():
        assert run.metrics["head"] == head and run.metrics["steps"] == 3
        assert not run.model.training
    stamps = {h: (tmp_path / h / "metrics.json").stat().st_mtime_ns for h in first}

    assert runs_to_train(_plan(tmp_path, scene)) == []
    again = run_study(_plan(tmp_path, scene), progress=False)
    assert [r.reused for r in again.values()] == [True, True]
    assert {h: r.metrics for h, r in again.items()} == {h: r.metrics for h, r in first.items()}
    assert {h: (tmp_path / h / "metrics.json").stat().st_mtime_ns for h in again} == stamps

    changed = _plan(tmp_path, scene)
    changed[1].overrides.append("train.steps=4")  # only the Duff run is another experiment
    assert [r.name for r in runs_to_train(changed)] == ["duff"]
    third = run_study(changed, progress=False)
    assert [r.reused for r in third.values()] == [True, False]
    assert third["duff"].metrics["steps"] == 4

    retrained = run_study(changed, progress=False, retrain=True)
    assert [r.reused for r in retrained.values()] == [False, False]


def test_run_names_must_be_unique(tmp_path, scene):
    runs = _plan(tmp_path, scene)
    runs[1].name = runs[0].name
    with pytest.raises(ValueError, match="unique"):
        run_study(runs, progress=False)
