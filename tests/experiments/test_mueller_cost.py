"""The cost study's three ways of applying a Mueller matrix describe the same light."""

from __future__ import annotations

import torch

from nesp_s2l2.experiments.mueller_cost import cost_markdown, cost_study, table_memory


def test_the_three_ways_agree_and_the_memory_counts_are_exact():
    res = cost_study(pairs=512, dtype=torch.float64, repeats=1)
    # Frame-free, compact and frame-based (rotations in and out of a θφ field) agree to
    # rounding: each is a different route to S2L2(M s; F_o).
    assert res["max_abs_difference"]["compact"] < 1e-12
    assert res["max_abs_difference"]["frame_based"] < 1e-12
    assert set(res["seconds_per_million"]) == {"frame_free", "compact", "frame_based"}
    assert res["ratio_to_frame_free"]["frame_free"] == 1.0
    memory = table_memory(10, torch.float32)
    assert memory == {
        "frame_free_full": 5760,
        "mueller_grid_frames": 640,
        "mueller_with_frames": 1360,
    }
    assert "| frame_based | float64 |" in cost_markdown([res])
