"""The seam-against-steps study (:mod:`nesp_s2l2.experiments.seam_steps`): its table, chart
and the probe-offset profile of a model."""

from __future__ import annotations

import json
import math

import pytest
import torch

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.eval.seam_limit import SeamLimitAccumulator, seam_probes
from nesp_s2l2.eval.views import evaluate_views, render_probes
from nesp_s2l2.experiments.seam_steps import (
    demo_curves,
    offset_profile,
    seam_steps_chart,
    steps_table,
)
from nesp_s2l2.train.config import config_from_dict
from nesp_s2l2.train.experiment import model_of

SMALL = {
    "pos_frequencies": 2,
    "dir_frequencies": 2,
    "width": 16,
    "depth": 1,
    "view_width": 16,
    "background_width": 8,
    "background_depth": 1,
}


def _point(step: int, j: float, lex: float) -> dict:
    return {
        "step": step,
        "s0_psnr": 30.0,
        "jump_score": j,
        "jump_excess": 0.1 * j,
        "band_rmse": 0.1,
        "outside_rmse": 0.05,
        "seam_limit_excess": lex,
    }


@pytest.mark.slow  # matplotlib
def test_table_and_chart_hold_every_seed_and_step(tmp_path):
    long_runs = {
        f"seed{k}": {
            "duff": [_point(s, 2.5 - 0.1 * i, 0.9) for i, s in enumerate((1000, 4000, 16000))],
            "s2l2": [_point(s, 1.0, 0.01) for s in (1000, 4000, 16000)],
        }
        for k in range(2)
    }
    default_runs = {"seed0": {"duff": [_point(4000, 2.4, 0.95)], "s2l2": [_point(4000, 1, 0)]}}
    table = steps_table({**long_runs, **{"x1_seed0": default_runs["seed0"]}})
    rows = [line for line in table.splitlines() if line.startswith("| seed") or "x1" in line]
    assert len(rows) == 2 * 3 + 1
    assert "| seed1 | 16000 | 2.30 | 0.230 | 0.100 / 0.050 | 0.900 | 0.010 | 30.00 |" in table
    out = seam_steps_chart(long_runs, default_runs, tmp_path / "chart.png", 4000)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    profiles = {"seed0 duff": {0.001: 0.36, 0.2: 0.31, 0.45: 0.19}}
    wide = seam_steps_chart(long_runs, default_runs, tmp_path / "wide.png", 4000, profiles)
    assert wide.stat().st_size > out.stat().st_size


def test_demo_curves_name_folders_by_parent_and_need_the_duff_run(tmp_path):
    """Runs of two budgets in x1/seed0 and x4/seed0 keep apart; S2L2 may be missing, Duff
    may not; without step snapshots a run gives its final metrics."""
    for budget, heads in (("x1", ("duff", "s2l2")), ("x4", ("duff",))):
        for head in heads:
            run = tmp_path / budget / "seed0" / head
            run.mkdir(parents=True)
            (run / "metrics.json").write_text(json.dumps({"steps": 4000, "s0_psnr": 30.0}))
    curves = demo_curves([tmp_path / "x1" / "seed0", tmp_path / "x4" / "seed0"], None)
    assert list(curves) == ["x1/seed0", "x4/seed0"]
    assert set(curves["x1/seed0"]) == {"duff", "s2l2"} and set(curves["x4/seed0"]) == {"duff"}
    assert curves["x4/seed0"]["duff"] == [{"step": 4000, "steps": 4000, "s0_psnr": 30.0}]
    (tmp_path / "x2" / "seed0" / "s2l2").mkdir(parents=True)
    with pytest.raises(FileNotFoundError, match="duff"):
        demo_curves([tmp_path / "x2" / "seed0"], None)


@pytest.fixture(scope="module")
def scene():
    return analytic_scene(size=12, train_azimuths=4, test_azimuths=(37.0, 131.0))


@pytest.mark.slow  # renders of two test views at seven probe offsets
@pytest.mark.parametrize("head", ["duff", "s2l2"])
def test_offset_profile_of_an_untrained_head(scene, head):
    """An untrained Duff head is continuous in the Duff frame: at the plane itself it is at
    or above the floor. S2L2 is continuous in camera frames: its error barely changes as the
    probes leave the plane, and its prediction does not jump there."""
    torch.manual_seed(0)
    config = config_from_dict({"name": "p", "model": {**SMALL, "head": head}})
    model = model_of(config, scene.scene_bbox, 3).eval()
    views = scene.splits["test"]
    profile = offset_profile(model, views, offsets=(0.001, 0.2, 0.45))
    assert list(profile) == [0.001, 0.2, 0.45]
    acc = SeamLimitAccumulator()
    for view in views:
        probes = seam_probes(view)
        acc.add(probes, render_probes(model, probes))
    limit = acc.result(None)
    assert profile[0.001] == pytest.approx(limit["seam_limit_rmse"], rel=1e-9)
    if head == "duff":
        assert profile[0.001] >= limit["seam_limit_floor"] * (1 - 1e-3)
        assert limit["seam_limit_jump"] > 0.05
    else:
        assert limit["seam_limit_jump"] < 1e-3
        assert max(profile.values()) - min(profile.values()) < 0.1 * profile[0.001]
    m = evaluate_views(model, views)
    assert m["seam_limit_rmse"] == pytest.approx(limit["seam_limit_rmse"], rel=1e-9)
    assert math.isfinite(m["seam_limit_excess"])
