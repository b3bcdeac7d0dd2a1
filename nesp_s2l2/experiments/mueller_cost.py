"""What frame-free Mueller matrices cost: time per million direction pairs and table memory.

Three ways to push light through one Mueller matrix per direction pair, timed side by side in
one run (interleaved rounds, so that load from other processes hits all alike; the per-round
ratios and their median are what to read, docs/mueller.md "Cost"):

- ``frame_free``: r_out = M̃ r_in, a 12 × 12 matrix on a 12-vector (the light arrives and
  leaves as S2L2 vectors, no frame anywhere);
- ``compact``: the same result from the 4 × 4 M and its two frames,
  S2L2(M · S2L2Inv(r_in; F_i); F_o) (:func:`nesp_s2l2.mueller.apply_compact`);
- ``frame_based``: what a frame-based renderer does, Stokes vectors in a frame field G:
  rotate s from G_i into F_i, apply M, rotate from F_o into G_o (two ``rotate_stokes``).

Memory is counted for a table of ``pairs`` direction pairs: M̃ (144 numbers a pair), the 4 × 4
table whose frames the grid defines (16), and the 4 × 4 table with both frames stored
(16 + 2 · 9).
"""

from __future__ import annotations

import statistics
from collections.abc import Callable
from typing import Any

import torch

from nesp_s2l2.experiments.s2l2_cost import device_timer
from nesp_s2l2.frames import rotate_stokes, theta_phi_frame
from nesp_s2l2.mueller import apply_compact, apply_frame_free, to_s2l2_mueller
from nesp_s2l2.rotations import random_rotations
from nesp_s2l2.s2l2 import to_s2l2

__all__ = ["cost_study", "table_memory", "cost_markdown"]

NUMBERS_PER_PAIR = {"frame_free_full": 144, "mueller_grid_frames": 16, "mueller_with_frames": 34}


def table_memory(pairs: int, dtype: torch.dtype = torch.float32) -> dict[str, int]:
    """Bytes of a table of ``pairs`` direction pairs in each layout."""
    size = torch.empty((), dtype=dtype).element_size()
    return {name: pairs * n * size for name, n in NUMBERS_PER_PAIR.items()}


def cost_study(
    pairs: int = 1 << 18,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str = "cpu",
    repeats: int = 7,
    seed: int = 0,
) -> dict[str, Any]:
    """Time the three ways over ``pairs`` random direction pairs; scale to a million pairs.

    Returns:
        ``{"pairs", "dtype", "device", "seconds_per_million": {way: best}, "ratio_to_frame_free":
        {way: median of per-round ratios}, "max_abs_difference": {way: vs frame_free},
        "memory_bytes_per_million_pairs": {...}}``.
    """
    if pairs < 1:
        raise ValueError(f"pairs: expected a positive count, got {pairs}")
    if repeats < 1:
        raise ValueError(f"repeats: expected a positive count, got {repeats}")
    device = torch.device(device)
    gen = torch.Generator().manual_seed(seed)
    count = min(pairs, 4096)  # distinct geometry, tiled up to ``pairs``
    frame_in = random_rotations(count, seed=seed + 1).repeat((pairs + count - 1) // count, 1, 1)
    frame_out = random_rotations(count, seed=seed + 2).repeat((pairs + count - 1) // count, 1, 1)
    frame_in, frame_out = frame_in[:pairs], frame_out[:pairs]
    mueller = torch.randn(pairs, 4, 4, generator=gen, dtype=torch.float64)
    stokes_in = torch.randn(pairs, 4, generator=gen, dtype=torch.float64)
    # The frame-based renderer's own frame field (θφ) about the same two directions.
    field_in = theta_phi_frame(frame_in[..., :, 2])
    field_out = theta_phi_frame(frame_out[..., :, 2])
    stokes_field = rotate_stokes(stokes_in, frame_in, field_in)
    r_in = to_s2l2(stokes_in, frame_in)
    mueller_ff = to_s2l2_mueller(mueller, frame_in, frame_out)

    def cast(t: torch.Tensor) -> torch.Tensor:
        return t.to(device=device, dtype=dtype).contiguous()

    m, mff, fi, fo, gi, go = map(
        cast, (mueller, mueller_ff, frame_in, frame_out, field_in, field_out)
    )
    r, s = cast(r_in), cast(stokes_field)

    def frame_based() -> torch.Tensor:
        local = rotate_stokes(s, gi, fi, validate=False)
        out = (m @ local.unsqueeze(-1)).squeeze(-1)
        return rotate_stokes(out, fo, go, validate=False)

    ways: dict[str, Callable[[], torch.Tensor]] = {
        "frame_free": lambda: apply_frame_free(mff, r, validate=False),
        "compact": lambda: apply_compact(m, fi, fo, r, validate=False),
        "frame_based": frame_based,
    }
    timer = device_timer(device)
    with torch.no_grad():
        results = {name: fn() for name, fn in ways.items()}  # warm-up and agreement check
        # All three describe the same light: compare in S2L2 (frame-based read out in G_o).
        reference = results["frame_free"].double().cpu()
        out_frame_based = to_s2l2(results["frame_based"].double().cpu(), field_out)
        diff = {
            "compact": float((results["compact"].double().cpu() - reference).abs().max()),
            "frame_based": float((out_frame_based - reference).abs().max()),
        }
        times: dict[str, list[float]] = {name: [] for name in ways}
        names = list(ways)
        for i in range(repeats):
            for name in names if i % 2 == 0 else names[::-1]:
                times[name].append(timer(ways[name]))
    scale = 1e6 / pairs
    ratios = {
        name: statistics.median(
            t / f for t, f in zip(times[name], times["frame_free"], strict=True)
        )
        for name in ways
    }
    return {
        "pairs": pairs,
        "dtype": str(dtype).removeprefix("torch."),
        "device": str(device),
        "threads": torch.get_num_threads(),
        "seconds_per_million": {name: min(t) * scale for name, t in times.items()},
        "ratio_to_frame_free": ratios,
        "max_abs_difference": diff,
        "memory_bytes_per_million_pairs": table_memory(1_000_000, dtype),
    }


def cost_markdown(results: list[dict[str, Any]]) -> str:
    """One markdown table row per way and dtype, then the memory table."""
    lines = [
        "| way | dtype | s per 10⁶ pairs (best) | time ÷ frame-free (median of rounds) | "
        "max \\|Δ\\| vs frame-free |",
        "|---|---|---:|---:|---:|",
    ]
    for res in results:
        for name, sec in res["seconds_per_million"].items():
            diff = res["max_abs_difference"].get(name)
            lines.append(
                f"| {name} | {res['dtype']} | {sec:.4f} | {res['ratio_to_frame_free'][name]:.2f} | "
                + ("—" if diff is None else f"{diff:.1e}")
                + " |"
            )
    lines += [
        "",
        "| table layout | numbers per pair | MB per 10⁶ pairs (float32) |",
        "|---|---:|---:|",
    ]
    memory = table_memory(1_000_000, torch.float32)
    for name, n in NUMBERS_PER_PAIR.items():
        lines.append(f"| {name} | {n} | {memory[name] / 1e6:.0f} |")
    return "\n".join(lines) + "\n"
