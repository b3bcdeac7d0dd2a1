"""The seam demo end to end on the tiny preset: both heads trained side by side as
subprocesses (live progress read from their logs), a second call reuses both runs, and a
changed config trains again."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nesp_s2l2.cli import rf_demo
from nesp_s2l2.eval.report import DEMO_METRICS, METRICS
from nesp_s2l2.train.parallel import _LogFollower

REPO = Path(__file__).resolve().parents[2]


def test_log_follower_reads_only_new_complete_records(tmp_path):
    log = tmp_path / "train_log.jsonl"
    follower = _LogFollower(log)
    assert follower.new_records() == []  # no file yet
    log.write_text('{"step": 1, "loss": 0.5}\n{"step": 2, "lo')  # second record half-written
    assert follower.new_records() == [{"step": 1, "loss": 0.5}]
    with open(log, "a") as fh:
        fh.write('ss": 0.4}\n')
    assert follower.new_records() == [{"step": 2, "loss": 0.4}]
    assert follower.new_records() == []
    log.write_text('{"step": 1, "loss": 0.9}\n')  # a fresh run replaced the log
    assert follower.new_records() == [{"step": 1, "loss": 0.9}]


@pytest.mark.slow
def test_rf_demo_trains_reuses_and_retrains(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(REPO)
    out = tmp_path / "demo"
    common = [
        "--config",
        "configs/experiments/tiny.yaml",
        "--out",
        str(out),
        f"data.root={tmp_path / 'tiny_data'}",
        "train.steps=12",
        "train.eval_every=0",
    ]
    assert rf_demo.main(common) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"s2l2", "duff"}
    for head, metrics in summary.items():
        assert metrics["head"] == head
        assert metrics["steps"] == 12
        assert (out / head / "render_test").is_dir()
    table = (out / "summary.md").read_text()
    for key in DEMO_METRICS:
        assert METRICS[key].label in table
    assert (out / "rf_demo.png").stat().st_size > 10_000
    err = capsys.readouterr().err
    assert "step 12" in err  # the live progress bars read the runs' logs
    stamp = {h: (out / h / "metrics.json").stat().st_mtime_ns for h in summary}

    assert rf_demo.main(common) == 0  # same config: both runs reused, nothing trained
    assert "reusing the finished run" in capsys.readouterr().out
    assert {h: (out / h / "metrics.json").stat().st_mtime_ns for h in summary} == stamp

    assert rf_demo.main([*common[:-2], "train.steps=14", "train.eval_every=0"]) == 0
    again = json.loads((out / "summary.json").read_text())
    assert {h: m["steps"] for h, m in again.items()} == {"s2l2": 14, "duff": 14}
