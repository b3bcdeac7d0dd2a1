"""Pareto fronts and the "no more than a scene needs" selection rule."""

from __future__ import annotations

import math
import random

from nesp_s2l2.eval.pareto import pareto_front, select_within


def _dominated(i: int, cost, acc) -> bool:
    return any(
        cost[j] <= cost[i] and acc[j] >= acc[i] and (cost[j] < cost[i] or acc[j] > acc[i])
        for j in range(len(cost))
    )


def test_front_matches_brute_force_domination():
    rng = random.Random(0)
    for _ in range(50):
        n = rng.randint(1, 30)
        cost = [rng.choice([1, 2, 3, 4, 5, 6]) * 1.0 for _ in range(n)]
        acc = [round(rng.uniform(10, 30), 1) for _ in range(n)]
        front = pareto_front(cost, acc)
        expected = {i for i in range(n) if not _dominated(i, cost, acc)}
        # Exact duplicates of a front point: only one of them is kept.
        assert {(cost[i], acc[i]) for i in front} == {(cost[i], acc[i]) for i in expected}
        assert [cost[i] for i in front] == sorted(cost[i] for i in front)
        assert all(acc[a] < acc[b] for a, b in zip(front, front[1:], strict=False))


def test_front_skips_non_finite_points():
    cost = [1.0, 2.0, math.nan, 4.0]
    acc = [10.0, math.inf, 30.0, 20.0]
    assert pareto_front(cost, acc) == [0, 3]


def test_selection_is_the_cheapest_within_tolerance():
    #           cheap, weak   mid, 0.1 dB below best   expensive, best
    cost = [1.0, 2.0, 3.0, 2.5]
    acc = [20.0, 25.9, 26.0, 25.0]
    assert select_within(cost, acc, 0.2) == 1
    assert select_within(cost, acc, 0.0) == 2
    assert select_within(cost, acc, 10.0) == 0
    assert select_within([], [], 0.2) is None
    # The selected point is always on the front.
    rng = random.Random(1)
    for _ in range(30):
        c = [rng.uniform(1, 10) for _ in range(12)]
        a = [rng.uniform(20, 27) for _ in range(12)]
        assert select_within(c, a, 0.2) in pareto_front(c, a)
