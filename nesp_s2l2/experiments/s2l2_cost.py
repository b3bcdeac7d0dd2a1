"""Throughput of the S2L2 round trip (to_s2l2 + from_s2l2) against one rotate_stokes.

:func:`benchmark` builds ``num_rays`` random rays (Duff frames of random directions; the
rotation goes to the θφ frame of the same direction) and times, interleaved over ``repeats``
rounds so that load from other processes hits all variants alike, the best time of:

- round trip ``from_s2l2(to_s2l2(s, F), F)`` with ``validate=False`` and ``validate=True``;
- ``rotate_stokes(s, F, G)`` with ``validate=False`` and ``validate=True``.

The ratio round trip / rotation is taken per round (same moment, same load) and its median
over the rounds is reported (goal: within 3×). Absolute timings on a shared CPU are not
meaningful; the ratio is. ``scripts/bench_s2l2.py`` is its command line.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import torch

from nesp_s2l2.frames import duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.s2l2 import from_s2l2, to_s2l2

__all__ = ["GOAL_RATIO", "benchmark", "device_timer", "report"]

GOAL_RATIO = 3.0


def device_timer(device: torch.device) -> Callable[[Callable[[], object]], float]:
    """A function that runs ``fn()`` once and returns its seconds (CUDA synchronized)."""

    def run(fn: Callable[[], object]) -> float:
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        start = time.perf_counter()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        return time.perf_counter() - start

    return run


def benchmark(
    num_rays: int, dtype: torch.dtype, device: torch.device, repeats: int, seed: int = 0
) -> dict[str, float]:
    """Best seconds per variant and the median per-round ratios ``ratio`` (validate=False)
    and ``ratio_validated``."""
    gen = torch.Generator().manual_seed(seed)
    z = torch.randn(num_rays, 3, generator=gen, dtype=torch.float64)
    stokes = torch.randn(num_rays, 4, generator=gen, dtype=torch.float64)
    frame = duff_frame(z).to(device=device, dtype=dtype)
    other = theta_phi_frame(z).to(device=device, dtype=dtype)
    stokes = stokes.to(device=device, dtype=dtype)

    variants: dict[str, Callable[[], object]] = {
        "round_trip": lambda: from_s2l2(
            to_s2l2(stokes, frame, validate=False), frame, validate=False
        ),
        "round_trip_validated": lambda: from_s2l2(to_s2l2(stokes, frame), frame),
        "rotate": lambda: rotate_stokes(stokes, frame, other, validate=False),
        "rotate_validated": lambda: rotate_stokes(stokes, frame, other),
    }
    timer = device_timer(device)
    for fn in variants.values():  # warm-up (allocator, kernels)
        fn()
    times: dict[str, list[float]] = {name: [] for name in variants}
    names = list(variants)
    with torch.no_grad():
        for i in range(repeats):
            # Alternate the order so that neither side systematically runs first.
            for name in names if i % 2 == 0 else names[::-1]:
                times[name].append(timer(variants[name]))
    best: dict[str, float] = {name: min(t) for name, t in times.items()}
    # Ratios of the times measured in the same round, then the median over rounds: robust
    # against load bursts from other processes that hit one variant's best time only.
    best["ratio"] = statistics.median(
        a / b for a, b in zip(times["round_trip"], times["rotate"], strict=True)
    )
    best["ratio_validated"] = statistics.median(
        a / b for a, b in zip(times["round_trip_validated"], times["rotate_validated"], strict=True)
    )
    return best


def report(best: dict[str, float], num_rays: int, dtype: torch.dtype, device: str) -> str:
    """The markdown table of :func:`benchmark`'s result, with the ratio against the goal."""
    lines = [
        f"S2L2 round trip vs rotate_stokes: {num_rays} rays, {str(dtype).replace('torch.', '')}, "
        f"{device}, {torch.get_num_threads()} threads (best time of the rounds)",
        "",
        "| operation | validate | ms | Mrays/s |",
        "|---|---|---:|---:|",
    ]
    for name, label, val in (
        ("round_trip", "to_s2l2 + from_s2l2", False),
        ("round_trip_validated", "to_s2l2 + from_s2l2", True),
        ("rotate", "rotate_stokes", False),
        ("rotate_validated", "rotate_stokes", True),
    ):
        sec = best[name]
        lines.append(f"| {label} | {val} | {1e3 * sec:.1f} | {num_rays / sec / 1e6:.1f} |")
    verdict = "within" if best["ratio"] <= GOAL_RATIO else "OVER"
    lines += [
        "",
        f"ratio round trip / rotation (median over rounds): {best['ratio']:.2f}× "
        f"(validate=False, {verdict} the "
        f"{GOAL_RATIO:g}× goal), {best['ratio_validated']:.2f}× (validate=True)",
    ]
    return "\n".join(lines) + "\n"
