"""Pareto fronts of accuracy against cost, and the "no more than a scene needs" rule.

A point dominates another when it costs no more and is at least as accurate, and is strictly
better in one of the two. The front is the set of points no other point dominates, sorted
by cost (so its accuracy increases along it).

Selection rule (the shipped default model): among the candidate points (one head, one
scene), take the best accuracy A*; the default is the CHEAPEST point whose accuracy is within
``tolerance`` of A* (0.2 dB of s0 PSNR), ties broken by accuracy. That point is always on the
front: a point dominating it would be cheaper and also within the tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["pareto_front", "select_within"]


def _finite(v: object) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(float(v))


def pareto_front(cost: Sequence[float], accuracy: Sequence[float]) -> list[int]:
    """Indices of the non-dominated points (minimize ``cost``, maximize ``accuracy``),
    sorted by increasing cost. Points with a non-finite value are never on the front."""
    if len(cost) != len(accuracy):
        raise ValueError(f"cost, accuracy: lengths differ ({len(cost)} vs {len(accuracy)})")
    idx = [i for i in range(len(cost)) if _finite(cost[i]) and _finite(accuracy[i])]
    # Cheapest first; among equal cost the most accurate first.
    idx.sort(key=lambda i: (float(cost[i]), -float(accuracy[i])))
    front: list[int] = []
    best = -math.inf
    for i in idx:
        if float(accuracy[i]) > best:
            front.append(i)
            best = float(accuracy[i])
    return front


def select_within(
    cost: Sequence[float], accuracy: Sequence[float], tolerance: float = 0.2
) -> int | None:
    """Index of the cheapest point within ``tolerance`` of the best accuracy (None if no
    point has finite values). See the module docstring for the rule."""
    if tolerance < 0:
        raise ValueError(f"tolerance: must be >= 0, got {tolerance}")
    front = pareto_front(cost, accuracy)
    if not front:
        return None
    best = max(float(accuracy[i]) for i in front)
    for i in front:  # increasing cost
        if float(accuracy[i]) >= best - tolerance:
            return i
    return front[-1]
