"""The time-to-quality arithmetic: when a curve first reaches a PSNR, seeds' mean curve, the
seam criteria and the peer's ratio."""

from __future__ import annotations

import numpy as np
import pytest

from nesp_s2l2.experiments.seam_seeds import seam_holds
from nesp_s2l2.experiments.time_to_quality import (
    mean_curve,
    plan_study,
    summarize,
    summary_markdown,
    time_to_reach,
)


def curve(points):
    return [
        {
            "elapsed": t,
            "step": i,
            "s0_psnr": p,
            "stokes_psnr": p,
            "jump_score": 1.0,
            "jump_excess": 0.0,
        }
        for i, (t, p) in enumerate(points)
    ]


def test_time_to_reach_interpolates_at_the_first_crossing():
    c = curve([(1, 10.0), (2, 20.0), (4, 30.0), (8, 25.0), (16, 31.0)])
    assert time_to_reach(c, 25.0) == pytest.approx(3.0)  # halfway from 20 dB at 2 s to 30 at 4
    assert time_to_reach(c, 30.0) == pytest.approx(4.0)
    assert time_to_reach(c, 30.5) == pytest.approx(8 + 8 * 5.5 / 6)  # after the dip
    assert time_to_reach(c, 5.0) == 1.0  # already there at the first snapshot
    assert time_to_reach(c, 32.0) is None


def test_mean_curve_averages_seeds_on_their_common_snapshots():
    a = curve([(1.0, 10.0), (2.0, 20.0), (3.0, 24.0)])
    b = curve([(1.2, 12.0), (2.2, 22.0)])
    m = mean_curve([a, b])
    np.testing.assert_allclose(m["elapsed"], [1.1, 2.1])
    np.testing.assert_allclose(m["mean"], [11.0, 21.0])
    np.testing.assert_allclose(m["std"], [1.0, 1.0])


@pytest.mark.parametrize(
    "duff_j, duff_jex, s2l2_jex, holds",
    [
        (2.5, 0.2, 0.01, True),
        (1.9, 0.2, 0.01, False),
        (2.5, 0.11, 0.01, False),
        (2.5, 0.2, -0.06, False),
        (2.0, 0.12, 0.05, True),
    ],
)
def test_seam_criteria(duff_j, duff_jex, s2l2_jex, holds):
    duff = {"jump_score": duff_j, "jump_excess": duff_jex}
    assert seam_holds({"s2l2": {"jump_excess": s2l2_jex}, "duff": duff}) is holds


def test_summary_ratio_is_the_peer_time_over_the_time_beside_it(tmp_path):
    names = [r.name for r in plan_study(tmp_path, [0, 1])]
    assert names == [
        "s2l2_seed0",
        "duff_seed0",
        "s2l2_seed1",
        "duff_seed1",
        "peer",
        "s2l2_beside_peer",
    ]
    curves = {
        "s2l2_seed0": curve([(1, 20.0), (90, 31.0)]),
        "s2l2_seed1": curve([(1, 22.0), (90, 30.0)]),
        "duff_seed0": curve([(1, 19.0), (90, 28.0)]),
        "duff_seed1": curve([(1, 19.0), (90, 27.0)]),
        "peer": curve([(100, 12.0), (300, 15.0)]),
        "s2l2_beside_peer": curve([(1, 10.0), (3, 20.0), (90, 31.0)]),
    }
    s = summarize(curves, [0, 1])
    assert s["peer"]["s2l2_time_to_peer_final"] == pytest.approx(2.0)  # 15 dB: 1 s + 2 s / 2
    assert s["peer"]["ratio"] == pytest.approx(150.0) and not s["peer"]["bound"]
    assert s["heads"]["s2l2"]["mean"]["s0_psnr"] == pytest.approx(30.5)
    assert s["s2l2_time_to_target"][0] == pytest.approx(1 + 89 * 10 / 11)
    assert s["s2l2_time_to_target"][1] == pytest.approx(90.0)
    table = summary_markdown(s)
    assert "| 150× |" in table and "30.50 ± 0.50 dB" in table
    # already past the peer at its first snapshot: an upper bound on the time
    curves["s2l2_beside_peer"] = curve([(0.5, 16.0), (90, 31.0)])
    bound = summarize(curves, [0, 1])
    assert bound["peer"]["bound"] and bound["peer"]["ratio"] == pytest.approx(600.0)
    assert "| ≤ 0.50 s | ≥ 600× |" in summary_markdown(bound)


def test_the_study_keeps_its_time_budget_while_the_demo_has_a_step_budget(tmp_path):
    """The chart is about time: the demo's runs here train 120 s (capped at 8000 steps), the
    peer its own 300 s, although the demo preset itself trains to a step budget."""
    from nesp_s2l2.train.config import load_config

    assert load_config("configs/experiments/demo.yaml").train.max_seconds is None
    for run in plan_study(tmp_path, [0]):
        train = load_config(run.config, list(run.overrides)).train
        expected = (300.0, 200000) if run.name == "peer" else (120.0, 8000)
        beside = run.name == "s2l2_beside_peer"
        assert (train.max_seconds, train.steps) == ((300.0, 8000) if beside else expected)
