"""The seam against training steps: what makes the Duff seam of the demo fade, and what does not.

Input: seam-demo folders (``nesp-s2l2 rf-demo --out <folder> train.seed=<k> …``; each holds
``<head>/`` runs). Runs trained with ``train.snapshot_steps`` are scored at each step snapshot
(:func:`nesp_s2l2.experiments.time_to_quality.full_curve` with ``by="step"``: the same
:func:`nesp_s2l2.eval.views.evaluate_views` as ``metrics.json``); runs without snapshots give
their final metrics only. :func:`seam_steps_chart` draws Duff's pixel metrics (J, Jex, band
and outside RMSE) and both heads' seam-limit excess Lex (:mod:`nesp_s2l2.eval.seam_limit`)
against steps, one line per seed. :func:`offset_profile` measures how wide the Duff head's
learnt bend across the plane is: its error on probe rays at growing distances from the plane,
in pixels (``scripts/seam_steps.py`` is the command line; docs/seam.md has the results).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch

from nesp_s2l2.data.types import PolarDataset, View
from nesp_s2l2.eval.seam_limit import SeamLimitAccumulator, seam_probes
from nesp_s2l2.eval.views import render_probes
from nesp_s2l2.experiments.time_to_quality import full_curve
from nesp_s2l2.io.atomic import save_figure_atomic
from nesp_s2l2.model.pipeline import PolarRadianceModel
from nesp_s2l2.train.snapshots import step_snapshot_paths

__all__ = ["HEADS", "demo_curves", "seam_steps_chart", "offset_profile", "steps_table"]

HEADS = ("s2l2", "duff")


def _final_point(run_dir: Path) -> list[dict]:
    m = json.loads((run_dir / "metrics.json").read_text())
    return [{"step": int(m["steps"]), **{k: v for k, v in m.items() if not isinstance(v, dict)}}]


def demo_curves(
    folders: list[str | os.PathLike], dataset: PolarDataset, device: str | None = "cpu"
) -> dict[str, dict[str, list[dict]]]:
    """``{"<parent>/<folder>": {head: curve}}`` (e.g. ``x4/seed0``): each head's step curve
    (step snapshots, then the final metrics), or its final metrics alone when it has no step
    snapshots. A folder needs
    the Duff head's run; the S2L2 run is optional (e.g. at budgets where only Duff is at
    stake)."""
    out: dict[str, dict[str, list[dict]]] = {}
    for folder in folders:
        folder = Path(folder)
        heads = {}
        for head in HEADS:
            run = folder / head
            if not (run / "metrics.json").is_file():
                if head == "duff":
                    raise FileNotFoundError(f"{run}: no metrics.json (run nesp-s2l2 rf-demo first)")
                continue
            heads[head] = (
                full_curve(run, dataset, device, by="step")
                if step_snapshot_paths(run)
                else _final_point(run)
            )
        out[f"{folder.parent.name}/{folder.name}"] = heads
    return out


def steps_table(curves: dict[str, dict[str, list[dict]]]) -> str:
    """Markdown: per seed and step, Duff's J, Jex, band / outside RMSE and Lex, and S2L2's
    Lex and s0 PSNR."""
    lines = [
        "| run | step | Duff J | Duff Jex | Duff band / outside RMSE | Duff Lex | S2L2 Lex "
        "| S2L2 s0 PSNR |",
        "|---|---:|---:|---:|---|---:|---:|---:|",
    ]
    for name, heads in curves.items():
        s2l2 = {p["step"]: p for p in heads.get("s2l2", [])}
        for p in heads["duff"]:
            q = s2l2.get(p["step"], {})
            lines.append(
                f"| {name} | {p['step']} | {p['jump_score']:.2f} | {p['jump_excess']:.3f} | "
                f"{p['band_rmse']:.3f} / {p['outside_rmse']:.3f} | {p['seam_limit_excess']:.3f} "
                f"| {_fmt(q.get('seam_limit_excess'), '.3f')} | {_fmt(q.get('s0_psnr'), '.2f')} |"
            )
    return "\n".join(lines) + "\n"


def _fmt(value: float | None, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def seam_steps_chart(
    long_runs: dict[str, dict[str, list[dict]]],
    default_runs: dict[str, dict[str, list[dict]]],
    out: str | os.PathLike,
    default_steps: int,
    profiles: dict[str, dict[float, float]] | None = None,
) -> Path:
    """Four panels against steps (log axis): Duff's J, Jex, band and outside RMSE, and both
    heads' Lex; a line per seed of ``long_runs`` (their step snapshots) and a marker per
    seed of ``default_runs`` (the shipped budget's final metrics, at ``default_steps``);
    the targets dashed. With ``profiles`` (``{label: offset_profile(...)}``) a fifth panel:
    each run's seam-limit RMSE against the probes' distance from the plane, in pixels.
    Written atomically to ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, all_axes = plt.subplots(1, 5 if profiles else 4, figsize=(21 if profiles else 17, 4.2))
    axes = all_axes[:4]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    panels = (
        ("jump_score", "Duff J (pixel pairs)", 2.0),
        ("jump_excess", "Duff Jex (pixel pairs)", 0.12),
        ("band_rmse", "Duff RMSE (s1, s2): band —, outside - -", None),
        ("seam_limit_excess", "seam-limit excess Lex: Duff —, S2L2 ···", 0.12),
    )
    for i, (name, heads) in enumerate(long_runs.items()):
        c = colors[i % len(colors)]
        duff = heads["duff"]
        steps = [p["step"] for p in duff]
        for ax, (key, _, _) in zip(axes, panels, strict=True):
            ax.plot(steps, [p[key] for p in duff], "-o", color=c, ms=3, label=name)
        axes[2].plot(steps, [p["outside_rmse"] for p in duff], "--", color=c, lw=1)
        s2 = heads.get("s2l2", [])
        axes[3].plot(
            [p["step"] for p in s2], [p["seam_limit_excess"] for p in s2], ":", color=c, lw=1.2
        )
    for j, heads in enumerate(default_runs.values()):
        duff = heads["duff"][-1]
        for ax, (key, _, _) in zip(axes, panels, strict=True):
            ax.plot(
                default_steps * (1 + 0.03 * (j - 4.5)),
                duff[key],
                "kx",
                ms=5,
                label="shipped budget (10 seeds)" if j == 0 else None,
            )
        if "s2l2" in heads:
            x = default_steps * (1 + 0.03 * (j - 4.5))
            axes[3].plot(x, heads["s2l2"][-1]["seam_limit_excess"], "k+")
    for ax, (_, title, target) in zip(axes, panels, strict=True):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("training steps")
        ax.set_title(title, fontsize=10)
        ax.axvline(default_steps, color="0.7", lw=0.8)
        if target is not None:
            ax.axhline(target, color="r", ls="--", lw=0.8)
        ax.grid(alpha=0.3)
    axes[3].axhline(0.0, color="0.5", lw=0.6)
    axes[0].legend(fontsize=7)
    if profiles:
        ax = all_axes[4]
        for label, profile in profiles.items():
            ax.plot(list(profile), list(profile.values()), "-o", ms=3, label=label)
        ax.set_xlabel("probe distance from the plane (pixels; 0.5: pixel centres)")
        ax.set_title("seam-limit RMSE (s1, s2) against the distance", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(
        "The Duff seam against training steps (lr schedule over each run's own budget; "
        "lines: 4× budget runs' snapshots, ×: the shipped budget)",
        fontsize=10,
    )
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_figure_atomic(fig, out, dpi=110)
    plt.close(fig)
    return out


def offset_profile(
    model: PolarRadianceModel,
    views: list[View],
    offsets: tuple[float, ...] = (0.001, 0.02, 0.05, 0.1, 0.2, 0.3, 0.45),
    chunk: int = 16384,
    device: torch.device | str = "cpu",
) -> dict[float, float]:
    """``{offset: seam-limit RMSE}``: the head's (s1, s2) error on probe rays ``offset`` of
    a pixel spacing either side of the plane (against the ground truth at the crossing):
    how far from the plane, in pixels, the Duff head's error reaches. At 0.5 the probes
    would be the pixel centres themselves, where the pixel metrics look."""
    out = {}
    for offset in offsets:
        acc = SeamLimitAccumulator()
        for view in views:
            probes = seam_probes(view, offset)
            if probes is not None:
                acc.add(probes, render_probes(model, probes, chunk, device))
        rmse = acc.result(None)["seam_limit_rmse"]
        out[float(offset)] = float("nan") if rmse is None else float(np.float64(rmse))
    return out
