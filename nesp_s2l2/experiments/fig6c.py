"""Paper Fig. 6(c): interpolating a pair of Stokes vectors under many world poses (Sec. 5.1).

Setup. Two rays δ apart with s = (1, 1, 0, 0) each, in the parallel-transported frames
F_i = M · Ry(∓δ/2) (x along the great circle joining them, y its normal); their midpoint has
the transported frame M. ``M`` is a fixed generic rotation (``BASE_FRAME``) so that no pose
puts a ray exactly on a frame-field singularity. World poses are R = rotation about each of
``num_dirs`` spherical-Fibonacci axes by ``num_angles`` angles 2πj/num_angles (the paper:
200 × 100 = 20,000); all rays and frames are rotated by R.

Methods (equal weights ½, ½; the target direction is the midpoint w* = R M ẑ):

- frame fields ``theta_phi``, ``duff``, ``mitsuba_camera``: each ray's Stokes vector is
  re-expressed in the field's frame at its own direction, the parameters are averaged, the
  average is read as Stokes in the field's frame at w* and rotated into R M;
- ``s2l2``: Eq. 23, S2L2Inv(½ S2L2(s_1) + ½ S2L2(s_2); R M);
- ``s2l2_renorm``: the same with r1..r10 divided by |½(z_1 + z_2)| = cos(δ/2).

Reported: mean and std over poses of (s1, s2) in the transported frame R M, against the
parallel-transport reference (1, 0). Analytic: S2L2 gives (cos⁴(δ/4), 0) for every pose
(docs/conventions.md), renormalized S2L2 (cos⁴(δ/4)/cos(δ/2), 0) = (1 + δ⁴/256 + ..., 0).

The Mitsuba camera field is the frame Mitsuba's ``stokes`` integrator writes for a camera
whose up vector is world +y (Mitsuba's default sensor orientation): ``camera_frame(−w, +ŷ)``,
singular at w = ±ŷ.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from nesp_s2l2.frames import camera_frame, duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.io.atomic import save_figure_atomic, write_text_atomic
from nesp_s2l2.rotations import axis_angle_matrix, rot_y, spherical_fibonacci
from nesp_s2l2.s2l2 import interpolate

__all__ = [
    "BASE_FRAME",
    "CAMERA_UP",
    "FRAME_FIELDS",
    "METHODS",
    "Fig6cResult",
    "world_poses",
    "transported_pair",
    "analytic_s1",
    "run_fig6c",
    "markdown_table",
    "plot_fig6c",
    "write_fig6c",
]

CAMERA_UP = (0.0, 1.0, 0.0)


def _generic_base_frame() -> torch.Tensor:
    # Rotation about a generic axis by a generic angle (fixed forever: results depend on it
    # only at the level of the frame-field methods' statistics).
    axis = torch.tensor([0.3, -0.5, 0.81], dtype=torch.float64)
    return axis_angle_matrix(axis, torch.tensor(0.9, dtype=torch.float64))


BASE_FRAME = _generic_base_frame()


def _mitsuba_camera_field(w: torch.Tensor) -> torch.Tensor:
    up = torch.tensor(CAMERA_UP, dtype=w.dtype, device=w.device)
    return camera_frame(-w, up)


FRAME_FIELDS: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {
    "theta_phi": theta_phi_frame,
    "duff": duff_frame,
    "mitsuba_camera": _mitsuba_camera_field,
}
METHODS = ("theta_phi", "duff", "mitsuba_camera", "s2l2", "s2l2_renorm")
METHOD_LABELS = {
    "theta_phi": "θφ frame",
    "duff": "Duff frame",
    "mitsuba_camera": "Mitsuba camera frame",
    "s2l2": "S2L2",
    "s2l2_renorm": "S2L2 renormalized",
    "parallel_transport": "parallel transport (reference)",
}


def world_poses(
    num_dirs: int = 200, num_angles: int = 100, dtype: torch.dtype = torch.float64
) -> torch.Tensor:
    """``(num_dirs · num_angles, 3, 3)`` rotations about Fibonacci axes by 2πj/num_angles."""
    if num_dirs < 1 or num_angles < 1:
        raise ValueError(
            f"num_dirs, num_angles: need at least 1 each, got {num_dirs}, {num_angles}"
        )
    axes = spherical_fibonacci(num_dirs, dtype)
    angles = 2 * math.pi * torch.arange(num_angles, dtype=dtype) / num_angles
    return axis_angle_matrix(axes[:, None, :], angles[None, :]).reshape(-1, 3, 3)


def transported_pair(
    delta: float, dtype: torch.dtype = torch.float64
) -> tuple[torch.Tensor, torch.Tensor]:
    """Frames of the two rays ``(2, 3, 3)`` and of their midpoint ``(3, 3)`` (before poses)."""
    base = BASE_FRAME.to(dtype)
    half = torch.tensor([-delta / 2, delta / 2], dtype=dtype)
    return base @ rot_y(half), base


def analytic_s1(method: str, delta: float) -> float | None:
    """Exact pose-independent s1 of a method (None for the frame fields)."""
    if method == "s2l2":
        return math.cos(delta / 4) ** 4
    if method == "s2l2_renorm":
        return math.cos(delta / 4) ** 4 / math.cos(delta / 2)
    if method == "parallel_transport":
        return 1.0
    return None


@dataclass
class Fig6cResult:
    """Per-method ``(P, 2)`` = (s1, s2) in the transported midpoint frame, for P poses."""

    delta_deg: float
    num_poses: int
    values: dict[str, torch.Tensor]

    def mean(self, method: str) -> torch.Tensor:
        return self.values[method].mean(0)

    def std(self, method: str) -> torch.Tensor:
        return self.values[method].std(0, correction=0)


def _frame_field_interpolation(
    field: Callable[[torch.Tensor], torch.Tensor],
    stokes: torch.Tensor,
    frames: torch.Tensor,
    frame_mid: torch.Tensor,
) -> torch.Tensor:
    field_frames = field(frames[..., :, 2])  # (2, P, 3, 3)
    in_field = rotate_stokes(stokes, frames, field_frames)
    averaged = in_field.mean(0)  # read as Stokes in the field's frame at the midpoint
    return rotate_stokes(averaged, field(frame_mid[..., :, 2]), frame_mid)


def run_fig6c(
    delta_deg: float = 90.0,
    num_dirs: int = 200,
    num_angles: int = 100,
    dtype: torch.dtype = torch.float64,
) -> Fig6cResult:
    """Interpolate the transported pair under every world pose with every method."""
    if not 0.0 < delta_deg < 180.0:
        raise ValueError(f"delta_deg: expected an angle in (0, 180) degrees, got {delta_deg}")
    delta = math.radians(delta_deg)
    poses = world_poses(num_dirs, num_angles, dtype)  # (P, 3, 3)
    pair, mid = transported_pair(delta, dtype)
    frames = poses[None] @ pair[:, None]  # (2, P, 3, 3)
    frame_mid = poses @ mid  # (P, 3, 3)
    stokes = torch.tensor([1.0, 1.0, 0.0, 0.0], dtype=dtype).expand(2, poses.shape[0], 4)
    weights = torch.full((2, poses.shape[0]), 0.5, dtype=dtype)
    values: dict[str, torch.Tensor] = {}
    for name, field in FRAME_FIELDS.items():
        values[name] = _frame_field_interpolation(field, stokes, frames, frame_mid)[:, 1:3]
    for name, renorm in (("s2l2", False), ("s2l2_renorm", True)):
        values[name] = interpolate(stokes, frames, weights, frame_mid, renormalize=renorm)[:, 1:3]
    return Fig6cResult(delta_deg=delta_deg, num_poses=poses.shape[0], values=values)


def _fixed(value: torch.Tensor) -> str:
    return f"{round(float(value), 6) + 0.0:.6f}"  # no "-0.000000"


def markdown_table(results: Sequence[Fig6cResult]) -> str:
    """One markdown table: per δ and method, mean ± std of s1, s2 and the analytic s1."""
    lines = [
        "| δ | method | mean s1 | std s1 | mean s2 | std s2 | exact s1 |",
        "|---:|---|---:|---:|---:|---:|---:|",
    ]
    for res in results:
        delta = math.radians(res.delta_deg)
        for method in METHODS:
            m, s = res.mean(method), res.std(method)
            exact = analytic_s1(method, delta)
            exact_txt = "—" if exact is None else f"{exact:.6f}"
            lines.append(
                f"| {res.delta_deg:g}° | {METHOD_LABELS[method]} | {_fixed(m[0])} | "
                f"{float(s[0]):.2e} | {_fixed(m[1])} | {float(s[1]):.2e} | {exact_txt} |"
            )
        lines.append(
            f"| {res.delta_deg:g}° | {METHOD_LABELS['parallel_transport']} | 1 | 0 | 0 | 0 | 1 |"
        )
    poses = ", ".join(sorted({str(r.num_poses) for r in results}))
    return (
        f"Interpolation of two rays δ apart at the midpoint, over {poses} world poses; "
        "(s1, s2) in the parallel-transported frame (reference (1, 0)).\n\n"
        + "\n".join(lines)
        + "\n"
    )


def plot_fig6c(results: Sequence[Fig6cResult]):  # -> matplotlib.figure.Figure
    """Mean ± std of s1 and s2 per method (one row per δ), reference dashed."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 2.6 * len(results) + 0.4))
    axes = fig.subplots(len(results), 2, squeeze=False)
    xs = list(range(len(METHODS)))
    labels = [METHOD_LABELS[m].replace(" frame", "\nframe") for m in METHODS]
    labels = [lbl.replace(" renormalized", "\nrenorm.") for lbl in labels]
    colors = ["#888888", "#888888", "#888888", "#1f77b4", "#2ca02c"]
    for row, res in enumerate(results):
        for comp, ref in ((0, 1.0), (1, 0.0)):
            ax = axes[row, comp]
            means = [float(res.mean(m)[comp]) for m in METHODS]
            stds = [float(res.std(m)[comp]) for m in METHODS]
            ax.bar(xs, means, yerr=stds, color=colors, capsize=4, alpha=0.85)
            ax.axhline(ref, ls="--", color="k", lw=1, label="parallel transport")
            ax.set_xticks(xs, labels, fontsize=7)
            ax.set_title(f"s{comp + 1}, δ = {res.delta_deg:g}° ({res.num_poses} poses)", fontsize=9)
            ax.grid(axis="y", alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Fig. 6(c): interpolated (s1, s2), mean ± std over world poses", fontsize=10)
    fig.tight_layout()
    return fig


def write_fig6c(
    results: Sequence[Fig6cResult], out_dir: str | os.PathLike[str], dpi: int = 90
) -> dict[str, Path]:
    """Write ``fig6c.png`` and ``fig6c.md`` into ``out_dir`` (atomically)."""
    out = Path(out_dir)
    return {
        "figure": save_figure_atomic(plot_fig6c(results), out / "fig6c.png", dpi=dpi),
        "table": write_text_atomic(out / "fig6c.md", markdown_table(results)),
    }
