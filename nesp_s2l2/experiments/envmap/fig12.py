"""Paper Fig. 12(b): gradient statistics at cubemap face boundaries vs one pixel away.

For every edge pixel of every face, the "gradient" towards its neighbour across the seam
(boundary) and, for comparison, the same difference one pixel inside the face (away); the
Frobenius norm over colour channels and components; the standard deviation of those norms
over all boundary pixels (:func:`nesp_s2l2.envmap.analysis.seam_gradient_stats`). Quantities:
s0; s1:2 in the cubemap frame field (the per-face Mitsuba camera frames); the S2L2 parameters
r1:10; and S2L2 mapped back to s1:2 (both pixels read in the edge pixel's frame — possible
because S2L2 is frame-free). A continuous quantity has similar statistics at the boundary and
one pixel away.
"""

from __future__ import annotations

import numpy as np

from nesp_s2l2.envmap.analysis import seam_gradient_stats
from nesp_s2l2.experiments.envmap.common import EnvmapFigure, markdown_table

__all__ = ["LABELS", "run_fig12", "plot_fig12"]

#: seam_gradient_stats key → table label.
LABELS = {"s0": "s0", "s12": "s1:2 (cube frame)", "r": "S2L2 r1:10", "s12_s2l2": "S2L2 → s1:2"}


def run_fig12(sources: dict[str, np.ndarray]) -> EnvmapFigure:
    """Boundary and one-pixel-away standard deviations for each ``(6, n, n, C, 4)`` cube.

    The payload maps each source to ``{key: (std at boundary, std 1 px away)}``.
    """
    payload, rows = {}, []
    for sname, cube in sources.items():
        stats = seam_gradient_stats(cube)
        payload[sname] = stats
        for key, label in LABELS.items():
            at, away = stats[key]
            rows.append([sname, label, at, away, at / away if away else float("nan")])
    table = markdown_table(["map", "quantity", "std at boundary", "std 1 px away", "ratio"], rows)
    return EnvmapFigure(payload, f"Gradient-norm standard deviations:\n\n{table}")


def plot_fig12(result: EnvmapFigure):  # -> matplotlib.figure.Figure
    """One bar chart per source: boundary vs one-pixel-away std for each quantity."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 3.4))
    axes = np.atleast_1d(fig.subplots(1, len(result.payload)))
    for ax, (sname, stats) in zip(axes, result.payload.items(), strict=True):
        x = np.arange(len(LABELS))
        at = [stats[k][0] for k in LABELS]
        away = [stats[k][1] for k in LABELS]
        ax.bar(x - 0.2, at, 0.4, label="boundary", color="tab:red")
        ax.bar(x + 0.2, away, 0.4, label="1 px away", color="tab:blue")
        ax.set_xticks(x, list(LABELS.values()), fontsize=7, rotation=15)
        ax.set_title(sname, fontsize=9)
        ax.set_ylabel("std of gradient norm", fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
