"""The sweep's chart (``pareto.png``) and Markdown summary."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from nesp_s2l2.eval.pareto import pareto_front
from nesp_s2l2.experiments.sweep.results import _num
from nesp_s2l2.experiments.sweep.spec import SweepSpec
from nesp_s2l2.io.atomic import save_figure_atomic

__all__ = ["plot_pareto", "summary_markdown"]


_HEAD_STYLE = {
    "s2l2": ("tab:blue", "o"),
    "duff": ("tab:red", "s"),
    "duff_linear": ("tab:orange", "^"),
    "theta_phi": ("tab:green", "D"),
}


def plot_pareto(rows: list[dict], path: str | os.PathLike, selection: dict | None = None):
    """``pareto.png``: per scene, s0 PSNR against training seconds, against counted
    training FLOPs (log) and against counted FLOPs per ray (log; the selection rule's cost);
    each head's points and its own front (a line), the overall front (black dashed, ringed
    points), the selected default (star)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = sorted({r["scene"] for r in rows}) or ["(none)"]
    axes_spec = [
        ("train_seconds", "training time (s, this CPU)", False),
        ("train_flops", "training FLOPs (counted)", True),
        ("flops_per_ray", "FLOPs per ray of a training step (counted)", True),
    ]
    fig, axes = plt.subplots(len(scenes), 3, figsize=(16, 3.9 * len(scenes)), squeeze=False)
    for si, scene in enumerate(scenes):
        srows = [r for r in rows if r["scene"] == scene]
        for ai, (xkey, xlabel, logx) in enumerate(axes_spec):
            ax = axes[si][ai]
            for head in [h for h in _HEAD_STYLE if any(r["head"] == h for r in srows)]:
                color, marker = _HEAD_STYLE[head]
                hr = [r for r in srows if r["head"] == head]
                x = [_num(r.get(xkey)) for r in hr]
                y = [_num(r.get("s0_psnr")) for r in hr]
                ax.scatter(x, y, color=color, marker=marker, alpha=0.45, s=28)
                f = pareto_front(x, y)
                ax.plot(
                    [x[i] for i in f],
                    [y[i] for i in f],
                    color=color,
                    marker=marker,
                    lw=1.6,
                    ms=5,
                    label=f"{head} (front of {len(hr)})",
                )
            x = [_num(r.get(xkey)) for r in srows]
            y = [_num(r.get("s0_psnr")) for r in srows]
            f = pareto_front(x, y)
            if f:
                ax.plot([x[i] for i in f], [y[i] for i in f], "k--", lw=1, label="overall front")
                ax.scatter(
                    [x[i] for i in f],
                    [y[i] for i in f],
                    facecolors="none",
                    edgecolors="k",
                    s=110,
                    lw=1.2,
                )
            if selection and scene in selection:
                for head, sel in selection[scene].items():
                    if head not in _HEAD_STYLE:
                        continue
                    r = sel["selected"]
                    ax.scatter(
                        [_num(r.get(xkey))],
                        [_num(r.get("s0_psnr"))],
                        marker="*",
                        s=260,
                        color=_HEAD_STYLE[head][0],
                        edgecolors="k",
                        zorder=5,
                        label=f"default {head} (≤{sel['tolerance_db']:g} dB of best)",
                    )
            if logx:
                ax.set_xscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel("s0 PSNR (dB, held-out views)")
            ax.set_title(f"{scene}: accuracy vs {xlabel.split(' (')[0]}")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=90)
    plt.close(fig)
    return Path(path)


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None or v == "":
        return "–"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "–"
        if abs(v) >= 1e5:
            return f"{v:.3g}"
        return f"{v:.{nd}f}"
    return str(v)


def summary_markdown(spec: SweepSpec, rows: list[dict], selection: dict) -> str:
    """A markdown report: the rule, the selected defaults, and the table of points."""
    lines = [f"# Sweep `{spec.name}` ({len(rows)} points)", ""]
    lines.append(
        f"Rule: per scene and head, the default is the configuration with the fewest counted "
        f"FLOPs per ray whose held-out s0 PSNR is within {spec.select_tolerance_db:g} dB of "
        f"the best point of that head (it is always on the head's Pareto front). "
        f"Shipped head: `{spec.select_head}`."
    )
    lines.append("")
    lines.append(
        "| scene | head | selected (FLOPs/ray, s0 PSNR) | config | best s0 PSNR | best config |"
    )
    lines.append("|---|---|---|---|---|---|")
    for scene, heads in selection.items():
        for head, sel in heads.items():
            s, b = sel["selected"], sel["best"]
            lines.append(
                f"| {scene} | {head} | {_num(s['flops_per_ray']):.3g}, "
                f"{_num(s['s0_psnr']):.2f} dB | {s['overrides']} | {_num(b['s0_psnr']):.2f} dB | "
                f"{b['overrides']} |"
            )
    lines.append("")
    cols = [
        "scene",
        "head",
        "overrides",
        "train_seconds",
        "flops_per_ray",
        "samples_per_second",
        "s0_psnr",
        "s1_rmse",
        "s2_rmse",
        "band_rmse",
        "jump_score",
        "jump_excess",
    ]
    lines.append("| " + " | ".join(cols) + " |")
    lines.append("|" + "---|" * len(cols))
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
    return "\n".join(lines) + "\n"
