"""Paper Fig. 5: two one-parameter motions of a polarized ray (Eq. 22).

The Stokes vector is s = (1, 1, 0, 0) — spin-2 part (s1, s2) = (1, 0) — in the moving frame
F(λ), λ ∈ [0, 2π], with the world frame F_g = I:

    F1(λ) = Rz(π/4) · Ry(λ),
    F2(λ) = Ry(π − λ)  for λ ≤ π,   Rx(π − λ)  for λ ≥ π.

F1 is Eq. 22's Rz(π/4)·Ry(λ + π/2) with λ shifted by π/2 (the same closed loop of frames):
as printed, Eq. 22 puts the Duff singularities at λ = 0 and π, while the paper's text (and
figure) has them at F1(π/2) = (x̂ + ŷ)/√2 and F1(3π/2) = −(x̂ + ŷ)/√2; the shift makes both
fall inside the plotted range, as in the paper.

Motion 1 sweeps the great circle through ±ẑ and ±(x̂ + ŷ)/√2: it crosses the Duff plane z = 0
at azimuth 45°, where the Duff frame turns (s1, s2) by 180°, and passes the θφ poles head-on,
where the θφ frame turns by π and (s1, s2) happens to stay continuous. Motion 2 goes
−ẑ → +ẑ through +x̂ and back through +ŷ: at +ẑ (λ = π) the θφ frame turns by π/2 and (s1, s2)
flips sign, while its Duff-plane crossings are at azimuths 0° and 90°, where the Duff frame
is continuous.

Samples sit at λ_k = 2π (k + ½)/N, so no sample lands exactly on a singular direction.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import torch

from nesp_s2l2.frames import duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.io.atomic import save_figure_atomic, write_text_atomic
from nesp_s2l2.rotations import rot_x, rot_y, rot_z
from nesp_s2l2.s2l2 import to_s2l2

__all__ = [
    "MOTIONS",
    "REPRESENTATIONS",
    "Fig5Result",
    "motion_frames",
    "run_fig5",
    "jump_table",
    "plot_fig5",
    "write_fig5",
]

MOTIONS = (1, 2)
REPRESENTATIONS = ("theta_phi", "duff", "s2l2")
LABELS = {"theta_phi": "θφ frame (s1, s2)", "duff": "Duff frame (s1, s2)", "s2l2": "S2L2 r1..r10"}


def motion_frames(motion: int, lam: torch.Tensor) -> torch.Tensor:
    """Frames F_motion(λ) of Eq. 22: ``lam`` ``(N,)`` (radians, in [0, 2π]) → ``(N, 3, 3)``."""
    if motion == 1:
        return rot_z(math.pi / 4, lam.dtype) @ rot_y(lam)
    if motion == 2:
        first = rot_y(math.pi - lam)
        second = rot_x(math.pi - lam)
        return torch.where((lam <= math.pi)[:, None, None], first, second)
    raise ValueError(f"motion: expected 1 or 2, got {motion!r}")


@dataclass
class Fig5Result:
    """Curves of both motions: ``lam`` ``(N,)`` and ``curves[motion][representation]``.

    ``theta_phi`` and ``duff`` curves are ``(N, 2)`` = (s1, s2) in that frame field; ``s2l2``
    curves are ``(N, 10)`` = r1..r10. ``jumps[motion][representation]`` is the largest
    Euclidean distance between consecutive samples.
    """

    lam: torch.Tensor
    curves: dict[int, dict[str, torch.Tensor]]
    jumps: dict[int, dict[str, float]]

    @property
    def step(self) -> float:
        return float(self.lam[1] - self.lam[0])


def _max_jump(values: torch.Tensor) -> float:
    return float(torch.linalg.vector_norm(values[1:] - values[:-1], dim=-1).amax())


def run_fig5(num_samples: int = 2000, dtype: torch.dtype = torch.float64) -> Fig5Result:
    """Evaluate both motions at ``num_samples`` values of λ in three representations."""
    if num_samples < 2:
        raise ValueError(f"num_samples: need at least 2 samples, got {num_samples}")
    lam = 2 * math.pi * (torch.arange(num_samples, dtype=dtype) + 0.5) / num_samples
    stokes = torch.tensor([1.0, 1.0, 0.0, 0.0], dtype=dtype)
    curves: dict[int, dict[str, torch.Tensor]] = {}
    jumps: dict[int, dict[str, float]] = {}
    for motion in MOTIONS:
        frames = motion_frames(motion, lam)
        z = frames[..., :, 2]
        curves[motion] = {
            "theta_phi": rotate_stokes(stokes, frames, theta_phi_frame(z))[..., 1:3],
            "duff": rotate_stokes(stokes, frames, duff_frame(z))[..., 1:3],
            "s2l2": to_s2l2(stokes, frames)[..., 1:11],
        }
        jumps[motion] = {rep: _max_jump(v) for rep, v in curves[motion].items()}
    return Fig5Result(lam=lam, curves=curves, jumps=jumps)


def jump_table(result: Fig5Result) -> str:
    """Markdown table of the largest jump between consecutive samples."""
    lines = [
        f"Largest jump between consecutive samples (step Δλ = {result.step:.4g} rad):",
        "",
        "| motion | " + " | ".join(LABELS[r] for r in REPRESENTATIONS) + " |",
        "|---|" + "---:|" * len(REPRESENTATIONS),
    ]
    for motion in MOTIONS:
        cells = " | ".join(f"{result.jumps[motion][r]:.3g}" for r in REPRESENTATIONS)
        lines.append(f"| {motion} | {cells} |")
    return "\n".join(lines) + "\n"


def plot_fig5(result: Fig5Result):  # -> matplotlib.figure.Figure
    """2 × 3 panels: rows = motions, columns = θφ, Duff, S2L2 (no pyplot state)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 5.2))
    axes = fig.subplots(2, 3, sharex=True)
    lam = result.lam.numpy()
    for row, motion in enumerate(MOTIONS):
        for col, rep in enumerate(REPRESENTATIONS):
            ax = axes[row, col]
            values = result.curves[motion][rep].numpy()
            if rep == "s2l2":
                for k in range(values.shape[1]):
                    ax.plot(lam, values[:, k], lw=1.0, label=f"r{k + 1}")
            else:
                ax.plot(lam, values[:, 0], lw=1.4, label="s1")
                ax.plot(lam, values[:, 1], lw=1.4, label="s2")
            jump = result.jumps[motion][rep]
            ax.set_title(f"motion {motion}: {LABELS[rep]}\nmax jump {jump:.3f}", fontsize=9)
            ax.set_ylim(-1.15, 1.15)
            ax.grid(alpha=0.3)
            if row == 1:
                ax.set_xlabel("λ (rad)")
    axes[0, 0].legend(fontsize=7, loc="lower left")
    axes[0, 2].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle("Fig. 5: s = (1, 0) in frames F1(λ), F2(λ) (Eq. 22)", fontsize=10)
    fig.tight_layout()
    return fig


def write_fig5(
    result: Fig5Result, out_dir: str | os.PathLike[str], dpi: int = 90
) -> dict[str, Path]:
    """Write ``fig5.png`` and ``fig5_jumps.md`` into ``out_dir`` (atomically)."""
    out = Path(out_dir)
    return {
        "figure": save_figure_atomic(plot_fig5(result), out / "fig5.png", dpi=dpi),
        "table": write_text_atomic(out / "fig5_jumps.md", jump_table(result)),
    }
