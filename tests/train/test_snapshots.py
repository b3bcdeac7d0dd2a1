"""Time and step snapshots (``train.snapshot_seconds``, ``train.snapshot_steps``) and the
quality curves scored from them.

The trainer's clock is replaced by one that advances exactly 0.5 s per step, so the steps
at which the snapshots are taken are known: the first step whose clock reaches each time.
"""

from __future__ import annotations

import json

import pytest

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.eval.views import evaluate_views
from nesp_s2l2.experiments import time_to_quality
from nesp_s2l2.experiments.time_to_quality import full_curve, score_snapshots
from nesp_s2l2.train.checkpoints import load_checkpoint
from nesp_s2l2.train.config import config_from_dict
from nesp_s2l2.train.runs import load_trained_model
from nesp_s2l2.train.snapshots import snapshot_paths, step_snapshot_paths
from nesp_s2l2.train.trainer import Trainer
from tests.train.train_helpers import TINY_MODEL, HalfSecondClock

TRAIN = {
    "steps": 6,
    "max_seconds": None,
    "batch_rays": 64,
    "seed": 1,
    "device": "cpu",
    "threads": 1,
    "checkpoint_every": 0,
    "log_every": 1,
    "bare_mlp_every": 0,
    "snapshot_seconds": [1.0, 2.0, 2.2, 3.0, 100.0],
    "snapshot_steps": [3, 6, 50],
}


@pytest.fixture(scope="module")
def dataset():
    return analytic_scene(size=8, train_azimuths=4, test_azimuths=(22.0, 113.0))


@pytest.fixture(scope="module")
def run(dataset, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("snapshots") / "run"
    config = config_from_dict(
        {"name": "snap", "model": TINY_MODEL, "train": TRAIN, "data": {"eval_split": "test"}}
    )
    trainer = Trainer(config, run_dir, dataset=dataset, progress=False)
    trainer.clock = HalfSecondClock().perf_counter
    trainer.train()
    return run_dir


@pytest.mark.slow  # a 6-step training run and its renders
def test_a_snapshot_is_the_first_step_past_each_time(run):
    saved = [load_checkpoint(p) for p in snapshot_paths(run)]
    # 0.5 s per step: 1.0 s at step 2, 2.0 at step 4, 2.2 and 3.0 both first reached at
    # steps 5 and 6; 100 s never (the run ends at step 6, 3 s).
    assert [s["target_seconds"] for s in saved] == [1.0, 2.0, 2.2, 3.0]
    assert [s["step"] for s in saved] == [2, 4, 5, 6]
    assert [s["elapsed"] for s in saved] == [1.0, 2.0, 2.5, 3.0]
    assert json.loads((run / "metrics.json").read_text())["snapshots"] == 4


@pytest.mark.slow  # a 6-step training run and its renders
def test_step_snapshots_are_taken_after_their_steps_and_score_like_the_final_model(run, dataset):
    paths = step_snapshot_paths(run)
    assert [p.name for p in paths] == ["s3.pt", "s6.pt"]  # step 50 never came
    assert [load_checkpoint(p)["step"] for p in paths] == [3, 6]
    assert json.loads((run / "metrics.json").read_text())["step_snapshots"] == 2
    curve = score_snapshots(run, dataset, by="step")
    final = json.loads((run / "metrics.json").read_text())
    assert [p["step"] for p in curve] == [3, 6]
    for key in ("s0_psnr", "seam_limit_excess", "jump_excess"):
        assert curve[-1][key] == pytest.approx(final[key], abs=1e-9)
    # the time curve's cache is its own
    assert [p["step"] for p in score_snapshots(run, dataset)] == [2, 4, 5, 6]


@pytest.mark.slow  # a 6-step training run and its renders
def test_the_last_snapshot_scores_as_the_final_model(run, dataset):
    curve = score_snapshots(run, dataset)
    final = json.loads((run / "metrics.json").read_text())
    assert [p["step"] for p in curve] == [2, 4, 5, 6]
    assert curve[-1]["s0_psnr"] == pytest.approx(final["s0_psnr"], abs=1e-9)
    assert curve[0]["s0_psnr"] != pytest.approx(curve[-1]["s0_psnr"], abs=1e-6)
    # the final metrics end the curve only when they are later than the last snapshot
    assert [p["step"] for p in full_curve(run, dataset)] == [2, 4, 5, 6]


@pytest.mark.slow  # a 6-step training run and its renders
def test_scores_are_cached_until_the_snapshots_change(run, dataset, monkeypatch):
    first = score_snapshots(run, dataset)

    def no_render(*args, **kwargs):
        raise AssertionError("rendered again although the snapshots did not change")

    monkeypatch.setattr(time_to_quality, "evaluate_views", no_render)
    assert score_snapshots(run, dataset) == first
    path = snapshot_paths(run)[0]
    path.write_bytes(path.read_bytes())  # rewritten: a new modification time
    with pytest.raises(AssertionError, match="rendered again"):
        score_snapshots(run, dataset)


@pytest.mark.slow  # a 6-step training run and its renders
def test_a_selection_of_views_and_times_scores_those_alone_in_its_own_cache(run, dataset):
    full = score_snapshots(run, dataset)
    names = [v.name for v in dataset.splits["test"]]
    one = score_snapshots(run, dataset, views=names[1:], seconds=[1.0, 3.0])
    assert [p["step"] for p in one] == [2, 6]  # t1.pt and t3.pt only
    alone = evaluate_views(load_trained_model(run)[1], dataset.splits["test"][1:])
    assert one[-1]["s0_psnr"] == pytest.approx(alone["s0_psnr"], abs=1e-9)
    assert one[-1]["s0_psnr"] != pytest.approx(full[-1]["s0_psnr"], abs=1e-6)  # 1 view of 2
    assert score_snapshots(run, dataset) == full  # the full curve's cache is untouched
    with pytest.raises(ValueError, match=r"views: \['nope'\] are not in the eval split"):
        score_snapshots(run, dataset, views=["nope"])
    with pytest.raises(ValueError, match=r"no time snapshots at \[7.0\] s"):
        score_snapshots(run, dataset, seconds=[7])


@pytest.mark.slow  # a 6-step training run and its renders
def test_a_fresh_run_in_the_folder_drops_the_old_snapshots(dataset, tmp_path):
    run_dir = tmp_path / "run"
    (run_dir / "snapshots").mkdir(parents=True)
    (run_dir / "snapshots" / "t5.pt").write_bytes(b"old")
    config = config_from_dict(
        {
            "name": "snap",
            "model": TINY_MODEL,
            "train": {**TRAIN, "steps": 1, "snapshot_seconds": [1e6]},
        }
    )
    Trainer(config, run_dir, dataset=dataset, progress=False).train()
    assert snapshot_paths(run_dir) == []
    with pytest.raises(ValueError, match="no time snapshots"):
        score_snapshots(run_dir, dataset)


@pytest.mark.parametrize(
    "value, message",
    [
        ("[2, 1]", "train.snapshot_seconds: must be strictly ascending, got [2.0, 1.0]"),
        ("[1, 1]", "strictly ascending"),
        ("[0, 1]", "train.snapshot_seconds[0]: must be > 0"),
    ],
)
def test_snapshot_times_are_checked(value, message):
    from nesp_s2l2.train.config import load_config

    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_config("configs/experiments/demo.yaml", [f"train.snapshot_seconds={value}"])


def test_snapshot_steps_are_checked():
    from nesp_s2l2.train.config import load_config

    with pytest.raises(ValueError, match="snapshot_steps: must be strictly ascending"):
        load_config("configs/experiments/demo.yaml", ["train.snapshot_steps=[4, 4]"])
    with pytest.raises(ValueError, match=r"snapshot_steps\[0\]"):
        load_config("configs/experiments/demo.yaml", ["train.snapshot_steps=[0]"])
