"""The lever table's runs: each a valid config on the CPU-time clock; the table reads metrics."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nesp_s2l2.experiments.levers import LEVERS, lever_jobs, lever_table
from nesp_s2l2.train.config import load_config

REPO = Path(__file__).resolve().parents[2]


def test_every_lever_is_a_valid_run_on_the_process_clock(tmp_path, monkeypatch):
    monkeypatch.chdir(REPO)
    jobs = lever_jobs(tmp_path, seconds=90.0)
    assert [j.name for j in jobs] == [lv.name for lv in LEVERS]
    assert len({j.name for j in jobs}) == len(jobs)
    configs = {j.name: load_config(j.config, j.overrides) for j in jobs}
    for cfg in configs.values():
        assert (cfg.train.clock, cfg.train.threads, cfg.train.max_seconds) == ("process", 1, 90.0)
    # The chain the page tells: the start is the earlier default, "cosine" today's default.
    assert configs["start"].train.batch_rays == 1024
    assert configs["start"].train.lr_schedule == "exponential"
    cosine = configs["cosine"]
    assert (cosine.train.batch_rays, cosine.model.pos_frequencies) == (256, 6)
    assert configs["rays256_freq6"].train.lr_schedule == "exponential"
    assert configs["duff"].model.head == "duff"


def test_unknown_levers_and_bad_budgets_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"unknown levers \['nope'\]"):
        lever_jobs(tmp_path, only=["nope"])
    with pytest.raises(ValueError, match="seconds"):
        lever_jobs(tmp_path, seconds=0)


def test_the_table_reads_each_runs_metrics(tmp_path):
    run = tmp_path / "start"
    run.mkdir()
    metrics = {
        "steps": 467,
        "samples_per_ray": 29.21,
        "s0_psnr": 23.816,
        "jump_score": 0.9,
        "jump_excess": -0.004,
    }
    (run / "metrics.json").write_text(json.dumps(metrics))
    table = lever_table(tmp_path, only=["start", "grid", "rays512"])
    assert "| 467 | 29.2 | 23.82 dB | 0.90 | -0.004 |" in table
    assert "| cheaper start | 512 rays" in table and "not run" in table
    grid = tmp_path / "grid"
    grid.mkdir()
    (grid / "metrics.json").write_text(json.dumps({**metrics, "s0_psnr": 25.516}))
    table = lever_table(tmp_path, only=["start", "grid"])
    assert "| 25.52 dB | 0.90 | -0.004 | +1.7 dB against start (kept) |" in table
