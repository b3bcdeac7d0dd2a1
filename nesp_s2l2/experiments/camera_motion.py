"""Camera motion and the Duff seam (paper Fig. 14): the seam stays fixed in the image when
the camera translates and turns with it when the camera rolls; S2L2 shows none.

From the first test view, novel cameras are rendered through the radiance-field renderer: the
view itself, translated up/down (world z) and sideways (camera right), and rolled by 15° and
30°. Per render it measures, on the prediction alone (:mod:`nesp_s2l2.eval.horizon_seam`):
the jump score J at the world horizon (pixels whose ray crosses d_z = 0), the row of the
largest mean vertical (s1, s2) step against the horizon row, the content's row (opacity
centroid), and the angle of the line through each column's largest step against the projected
horizon's angle. ``scripts/camera_motion.py`` is the command line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from nesp_s2l2.data.types import View
from nesp_s2l2.eval.horizon_seam import (
    horizon_jump_score,
    horizon_line_angle,
    horizon_rows,
    opacity_centroid,
    roll_view,
    row_step_profile,
    seam_line_angle,
    translate_view,
    vertical_steps,
)
from nesp_s2l2.eval.views import render_view
from nesp_s2l2.io.atomic import save_figure_atomic, write_json_atomic, write_text_atomic
from nesp_s2l2.model import PolarRadianceModel
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.runs import load_run, train_or_reuse

__all__ = [
    "QUICK_OVERRIDES",
    "train_heads",
    "camera_variants",
    "measure_variants",
    "records_table",
    "camera_motion_figure",
    "run_camera_motion",
]

# Overrides of --quick: the tiny dataset preset, a smaller batch and fewer bins.
QUICK_OVERRIDES = (
    "data.root=data/tiny",
    "data.generate=configs/data/tiny.yaml",
    "train.batch_rays=1024",
    "sampler.num_samples=64",
)


def train_heads(
    experiment: str, heads: list[str], out: Path, seconds: float, extra: list[str]
) -> dict[str, str]:
    """Train (or reuse) each head on ``experiment`` for ``seconds`` into ``out/runs/<head>``."""
    runs = {}
    for head in heads:
        ov = [
            f"model.head={head}",
            f"train.max_seconds={seconds}",
            "train.steps=100000",
            "train.bare_mlp_every=0",
            *extra,
        ]
        run_dir = out / "runs" / head
        train_or_reuse(load_config(experiment, ov), run_dir, progress=True)
        runs[head] = str(run_dir)
    return runs


def camera_variants(view: View, radius_hint: float) -> list[tuple[str, View]]:
    """(label, view): the view, moved up/down by 8 % of ``radius_hint``, sideways by 12 %,
    and rolled by 15° and 30°."""
    right = torch.as_tensor(view.c2w, dtype=torch.float64)[:3, 0]
    d = 0.08 * radius_hint
    return [
        ("base", view),
        (f"up {d:.2f}", translate_view(view, [0.0, 0.0, d], "up")),
        (f"down {d:.2f}", translate_view(view, [0.0, 0.0, -d], "down")),
        (f"right {1.5 * d:.2f}", translate_view(view, (1.5 * d * right).tolist(), "right")),
        ("roll 15°", roll_view(view, 15.0, "roll15")),
        ("roll 30°", roll_view(view, 30.0, "roll30")),
    ]


def measure_variants(
    models: dict[str, PolarRadianceModel], variants: list[tuple[str, View]]
) -> tuple[list[dict], dict]:
    """Render every (camera, head); returns the measurement records and the renders."""
    records, renders = [], {}
    for label, view in variants:
        for head, model in models.items():
            r = render_view(model, view)
            dirs = r["directions"].double()
            prof = row_step_profile(r["stokes"])
            hrows = horizon_rows(dirs)
            hrow = float(hrows[hrows >= 0].double().median()) if (hrows >= 0).any() else math.nan
            records.append(
                {
                    "camera": label,
                    "head": head,
                    "jump_score_horizon": horizon_jump_score(r["stokes"], dirs),
                    "seam_row": int(torch.argmax(prof)),
                    "horizon_row": hrow,
                    "content_row": opacity_centroid(r["opacity"])[0],
                    "seam_angle_deg": seam_line_angle(r["stokes"], dirs, window=3),
                    "horizon_angle_deg": horizon_line_angle(dirs),
                }
            )
            renders[(label, head)] = (r, dirs)
    return records, renders


def records_table(records: list[dict]) -> str:
    """Markdown table of :func:`measure_variants` records."""
    lines = [
        "| camera | head | J at horizon | horizon row (median) | content row | "
        "seam angle (deg) | horizon angle (deg) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in records:
        j = r["jump_score_horizon"]
        jt = "–" if j is None else f"{j:.2f}"
        lines.append(
            f"| {r['camera']} | {r['head']} | {jt} | "
            f"{r['horizon_row']:.0f}/{r['horizon_row'] + 1:.0f} | {r['content_row']:.1f} | "
            f"{r['seam_angle_deg']:.1f} | {r['horizon_angle_deg']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def run_camera_motion(runs: dict[str, str], out: Path) -> str:
    """Measure trained runs (``{"duff": dir, "s2l2": dir}``) under the camera variants; writes
    ``camera_motion.md`` / ``.json`` / ``.png`` into ``out``; returns the table."""
    models = {}
    dataset = None
    for head, run in runs.items():
        _, model, dataset = load_run(run, "cpu", dataset)
        models[head] = model
    base = dataset.splits["test"][0]
    pos = torch.as_tensor(base.c2w, dtype=torch.float64)[:3, 3]
    variants = camera_variants(base, float(pos.norm()))
    records, renders = measure_variants(models, variants)
    table = records_table(records)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "camera_motion.md", table)
    write_json_atomic(out / "camera_motion.json", {"runs": runs, "records": records})
    camera_motion_figure(variants, renders, out / "camera_motion.png")
    return table


def camera_motion_figure(variants: list, renders: dict, path: Path) -> None:
    """s1/s0 and vertical-step maps per camera (rows) for both heads, horizon dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = [("duff", "s1"), ("duff", "step"), ("s2l2", "s1"), ("s2l2", "step")]
    fig, axes = plt.subplots(len(variants), 4, figsize=(8.4, 2.1 * len(variants)), squeeze=False)
    for i, (label, _) in enumerate(variants):
        for j, (head, kind) in enumerate(cols):
            ax = axes[i][j]
            r, dirs = renders[(label, head)]
            st = r["stokes"].double()
            if kind == "s1":
                im = (st[..., 1] / st[..., 0].clamp_min(1e-6)).mean(-1).numpy()
                ax.imshow(im, cmap="RdBu_r", vmin=-1, vmax=1)
            else:
                # One colour scale per row (both heads): S2L2's steps shown at Duff's scale.
                vmax = max(
                    float(vertical_steps(renders[(label, h)][0]["stokes"]).max())
                    for h in ("duff", "s2l2")
                )
                ax.imshow(vertical_steps(st).numpy(), cmap="magma", vmin=0, vmax=vmax)
            hr = horizon_rows(dirs).numpy().astype(float)
            hr[hr < 0] = np.nan
            ax.plot(np.arange(len(hr)), hr + 0.5, "--", color="lime", lw=0.8)
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(
                    f"{head}: {'s1/s0' if kind == 's1' else '|Δ(s1,s2)| vertical'}", fontsize=8
                )
            if j == 0:
                ax.set_ylabel(label, fontsize=8)
    fig.suptitle(
        "Novel cameras: the Duff seam follows the horizon (dashed), not the scene", fontsize=9
    )
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=56)
    plt.close(fig)
