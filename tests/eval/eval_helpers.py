"""Shared by the evaluation tests: the smallest field config that renders the analytic scene."""

from __future__ import annotations

# A 1 x 16 trunk, 8 bins, no occupancy grid: renders a 12 x 12 view in milliseconds.
SMALL = {
    "model": {
        "head": "s2l2",
        "pos_frequencies": 2,
        "dir_frequencies": 2,
        "width": 16,
        "depth": 1,
        "skip": None,
        "view_width": 16,
        "background_width": 8,
        "background_depth": 1,
    },
    "sampler": {"num_samples": 8, "warmup_samples": 4, "occupancy": False},
}
