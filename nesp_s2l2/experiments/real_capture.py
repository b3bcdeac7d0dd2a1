"""A real capture: its own noise ceiling, and the held-out quality of runs trained on it
against training time (docs/real_capture.md).

**Noise ceiling** (:func:`malus_noise_ceiling`): how far the polarizer-angle images are from
the Malus fit of their angles, and the s0 PSNR a perfect model could score against them.

With the four angles 0°, 45°, 90°, 135° a pixel's intensities I_θ = ½ (s0 + s1 cos 2θ +
s2 sin 2θ) + n_θ fit Malus's law up to one residual direction: the least-squares residual of
each image is ±r with r = (I0 − I45 + I90 − I135) / 4. For noise n_θ independent between the
images with variance σ², var(r) = σ² / 4, and the measured s0 = ΣI / 2 (the angles reader's,
:mod:`nesp_s2l2.data.formats.angles`) has noise variance σ² = 4 var(r): the mean square error a
model that predicts the true s0 exactly still scores against the measurement. So the ceiling is
s0 PSNR = −10 log10(4 mean r²) (peak 1, the project's metric). Correlated noise (JPEG blocks, a
polarizer that is not ideal) makes it an estimate, not a bound. ``scripts/real_capture_noise.py``
is the command line (docs/real_capture.md).

**Quality against time** (:func:`capture_curves`, :func:`capture_chart`,
:func:`capture_table`): each head's run (``nesp-train`` with ``configs/experiments/
wwbottle.yaml`` and ``train.snapshot_seconds``) scored at its time snapshots by
:func:`~nesp_s2l2.experiments.time_to_quality.score_snapshots`, at the views' full
resolution: the curve on a subset of the held-out views (each full view costs about half a
minute of one CPU thread), the table's times on all of them. ``scripts/real_capture.py`` is
the command line.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from nesp_s2l2.data.formats.angles import linearize, read_picture
from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.eval.metrics import psnr
from nesp_s2l2.experiments.time_to_quality import final_point, score_snapshots
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.snapshots import snapshot_paths

__all__ = [
    "ANGLES",
    "TARGETS",
    "malus_noise_ceiling",
    "trivial_baselines",
    "resolution_ceiling",
    "capture_curves",
    "capture_chart",
    "capture_table",
]

# The real-capture targets: S2L2's held-out s0 PSNR (dB) by a training time (s)
TARGETS = ((900.0, 25.0), (3600.0, 27.0))

ANGLES = (0, 45, 90, 135)


def _angle_path(root: Path, angle: int, view: str) -> Path:
    folder = root / f"I-{angle:02d}"
    hits = sorted(folder.glob(f"{view}.*"))
    if not hits:
        raise FileNotFoundError(f"{folder}: no image of view {view!r} at {angle}°")
    return hits[0]


def _linear(path: Path, response: str) -> np.ndarray:
    """``(H, W, C)`` float64 linear values of one image (integer codes scaled to [0, 1])."""
    code = read_picture(path)
    if np.issubdtype(code.dtype, np.integer):
        return linearize(code.astype(np.float64) / np.iinfo(code.dtype).max, response)
    return code.astype(np.float64)


def malus_noise_ceiling(
    root: str | os.PathLike, views: list[str], response: str = "srgb"
) -> dict[str, float]:
    """The Malus residual and noise ceiling of ``views`` (names, e.g. ``"000"``) of an
    ``I-00/ I-45/ I-90/ I-135/`` capture at ``root``, with the camera ``response`` undone
    (``srgb`` | ``linear`` | ``gamma:<γ>``); pooled over every pixel and colour.

    Returns ``residual_rms`` (r), ``residual_rel`` (r ÷ the RMS of s0), ``s0_noise_rmse``
    (2 r_rms) and ``s0_psnr_ceiling`` (dB)."""
    root = Path(root)
    sq = s0_sq = 0.0
    n = 0
    for view in views:
        i0, i45, i90, i135 = (_linear(_angle_path(root, a, view), response) for a in ANGLES)
        r = (i0 - i45 + i90 - i135) / 4.0
        s0 = (i0 + i45 + i90 + i135) / 2.0
        sq += float(np.square(r).sum())
        s0_sq += float(np.square(s0).sum())
        n += r.size
    if not n:
        raise ValueError("views: none given")
    mean_sq = sq / n
    return {
        "residual_rms": math.sqrt(mean_sq),
        "residual_rel": math.sqrt(mean_sq) / math.sqrt(s0_sq / n),
        "s0_noise_rmse": 2.0 * math.sqrt(mean_sq),
        "s0_psnr_ceiling": math.inf if mean_sq == 0 else -10.0 * math.log10(4.0 * mean_sq),
    }


def resolution_ceiling(
    root: str | os.PathLike,
    views: list[str],
    factors: Sequence[int] = (2, 4, 8),
    response: str = "srgb",
) -> dict[int, dict[str, float]]:
    """How much resolution a PSNR needs: each view's measured s0 ``(H, W, C)`` (ΣI / 2 of its
    ``I-00 … I-135`` images, ``response`` undone) box-filtered over d × d pixels and scaled
    back up bilinearly, scored against itself (s0 PSNR, peak 1): ``{d: {view: dB}}``. A model
    that holds no detail finer than d pixels scores about this at best."""
    import torch.nn.functional as F

    root = Path(root)
    out: dict[int, dict[str, float]] = {int(d): {} for d in factors}
    for view in views:
        s0 = sum(_linear(_angle_path(root, a, view), response) for a in ANGLES) / 2.0
        image = torch.from_numpy(np.ascontiguousarray(s0)).permute(2, 0, 1)[None]
        for d in out:
            if d < 1:
                raise ValueError(f"factors: each must be >= 1, got {d}")
            low = F.avg_pool2d(image, d)
            up = F.interpolate(low, size=image.shape[-2:], mode="bilinear", align_corners=False)
            out[d][view] = psnr(float(((up - image) ** 2).mean()))
    return out


def trivial_baselines(dataset: PolarDataset) -> dict[str, float]:
    """Held-out s0 PSNR (the project's metric: linear s0, peak 1, observed entries of every
    ``test`` view pooled) of predictions that know no geometry, from the ``train`` views:
    ``constant`` (their mean s0 per colour), ``mean_image`` (their per-pixel mean s0) and
    ``nearest_view`` (the s0 image of the training camera nearest to each test camera). The
    floor a radiance field has to clear."""
    train, test = dataset.splits.get("train") or [], dataset.splits.get("test") or []
    if not train or not test:
        raise ValueError("trivial_baselines: the dataset needs train and test views")
    total = sum(v.stokes[..., 0].double() for v in train)
    mean_image = total / len(train)  # (H, W, C)
    constant = mean_image.mean(dim=(0, 1))  # (C,)
    centres = torch.stack([v.c2w[:3, 3].double() for v in train])
    sq = {"constant": 0.0, "mean_image": 0.0, "nearest_view": 0.0}
    count = 0
    for view in test:
        s0 = view.stokes[..., 0].double()
        seen = torch.ones_like(s0, dtype=torch.bool) if view.mask is None else view.mask[..., 0]
        nearest = train[int((centres - view.c2w[:3, 3].double()).norm(dim=-1).argmin())]
        for key, guess in (
            ("constant", constant.expand_as(s0)),
            ("mean_image", mean_image),
            ("nearest_view", nearest.stokes[..., 0].double()),
        ):
            sq[key] += float(((s0 - guess)[seen] ** 2).sum())
        count += int(seen.sum())
    return {key: psnr(value / count) for key, value in sq.items()}


def capture_curves(
    runs: dict[str, str | os.PathLike],
    curve_views: Sequence[str] | None = None,
    table_seconds: Sequence[float] = (900.0,),
    device: str | None = "cpu",
    final: bool = True,
) -> dict[str, dict[str, list[dict]]]:
    """Score each run of ``runs`` (``{label: run folder}``, e.g. ``{"s2l2": …, "duff": …}``)
    at its time snapshots, on its own dataset (its ``config.yaml``'s ``data``, read once per
    run): ``curve`` every snapshot on ``curve_views`` (names of held-out views; None: all),
    ``table`` the snapshots at ``table_seconds`` on every held-out view, then (``final``)
    the run's own final metrics (``metrics.json``: every held-out view at the end of its
    budget, the model of its last snapshot, not rendered again). Points as
    :data:`~nesp_s2l2.experiments.time_to_quality.CURVE_KEYS`. Each snapshot is scored and
    cached on its own (in the run's ``snapshots/``), so a call while the run is still
    training scores what is there and a later call only the snapshots added since."""
    out: dict[str, dict[str, list[dict]]] = {}
    for label, run_dir in runs.items():
        config = load_config(Path(run_dir) / "config.yaml")
        times = [float(p.stem[1:]) for p in snapshot_paths(run_dir)]
        if not times:
            raise ValueError(f"{run_dir}: no time snapshots (train with train.snapshot_seconds)")
        dataset = prepare_dataset(config.data)
        curve = [
            point
            for t in times
            for point in score_snapshots(run_dir, dataset, device, views=curve_views, seconds=[t])
        ]
        wanted = {float(t) for t in table_seconds}
        table = [
            point
            for t in times
            if t in wanted
            for point in score_snapshots(run_dir, dataset, device, seconds=[t])
        ]
        if final and (Path(run_dir) / "metrics.json").is_file():
            table.append(final_point(run_dir))  # every held-out view, the end of the budget
        out[label] = {"curve": curve, "table": table}
    return out


def capture_chart(
    scored: dict[str, dict[str, list[dict]]],
    path: str | os.PathLike,
    curve_views: int | None = None,
    targets: Sequence[tuple[float, float]] = TARGETS,
    ceiling: float | None = None,
) -> Path:
    """s0 PSNR (whole image, and inside the object mask where scored) against training
    minutes for each run of ``scored`` (:func:`capture_curves`), with the targets (S2L2's
    PSNR by a time), how far S2L2's full-split point at each target's time is from it, and
    the table's full-split points; ``curve_views``: how many views the curve was scored on
    (for the legend); ``ceiling``: the data's noise ceiling (dB, :func:`malus_noise_ceiling`)
    as a line. Written atomically as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from nesp_s2l2.io.atomic import save_figure_atomic

    colours = {"s2l2": "tab:blue", "duff": "tab:red"}
    names = {"s2l2": "S2L2", "duff": "Duff"}
    fig, ax = plt.subplots(figsize=(7.0, 4.4))
    for label, runs in scored.items():
        colour = colours.get(label, None)
        name = names.get(label, label)
        curve = runs["curve"]
        t = [p["elapsed"] / 60.0 for p in curve]
        subset = "" if curve_views is None else f", {curve_views} held-out views"
        ax.plot(
            t,
            [p["s0_psnr"] for p in curve],
            "-o",
            ms=4,
            color=colour,
            label=f"{name}: whole image{subset}",
        )
        inside = [p.get("s0_psnr_object") for p in curve]
        if any(v is not None for v in inside):
            ax.plot(
                t,
                inside,
                "--^",
                ms=4,
                color=colour,
                alpha=0.7,
                label=f"{name}: inside the object mask",
            )
        table = runs["table"]
        ax.plot(
            [p["elapsed"] / 60.0 for p in table],
            [p["s0_psnr"] for p in table],
            "s",
            ms=8,
            mfc="none",
            color=colour,
            label=f"{name}: all held-out views",
        )
    reached = {p["elapsed"]: p["s0_psnr"] for p in scored.get("s2l2", {}).get("table", [])}
    for seconds, target_db in targets:
        minutes = seconds / 60.0
        ax.plot([minutes], [target_db], "*", ms=14, color="gold", mec="k")
        ax.annotate(
            f"S2L2 target: {target_db:g} dB by {minutes:g} min",
            (minutes, target_db),
            xytext=(0, 9),
            textcoords="offset points",
            ha="center",
            fontsize=8,
        )
        # the S2L2 point scored on every view at about this time: how far off it is
        near = [t for t in reached if abs(t - seconds) <= 0.05 * seconds]
        if near:
            got = reached[near[0]]
            ax.annotate(
                "",
                (minutes, got),
                xytext=(minutes, target_db),
                arrowprops={"arrowstyle": "<->", "color": "0.4", "lw": 0.9},
            )
            ax.annotate(
                f"{got - target_db:+.1f} dB",
                (minutes, 0.5 * (got + target_db)),
                xytext=(5, 0),
                textcoords="offset points",
                fontsize=8,
                color="0.3",
            )
    if ceiling is not None:
        ax.axhline(ceiling, ls=":", color="0.3", lw=0.9)
        ax.annotate(
            f"the data's noise ceiling, {ceiling:g} dB",
            (0.0, ceiling),
            xytext=(2, -11),
            textcoords="offset points",
            fontsize=8,
            color="0.3",
        )
    ax.set_xlabel("training time (minutes of one CPU thread)")
    ax.set_ylabel("held-out s0 PSNR (dB)")
    ax.set_title("A real capture (612 × 512, held-out views at full resolution)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center", bbox_to_anchor=(0.62, 0.5))
    try:
        return save_figure_atomic(fig, path)
    finally:
        plt.close(fig)


TABLE_KEYS = (
    ("s0_psnr", "s0 PSNR (dB)", "{:.2f}"),
    ("s0_psnr_object", "s0 PSNR in the mask (dB)", "{:.2f}"),
    ("stokes_psnr", "Stokes PSNR (dB)", "{:.2f}"),
    ("s1_rmse", "s1 RMSE", "{:.4f}"),
    ("s2_rmse", "s2 RMSE", "{:.4f}"),
    ("aolp_error_object_deg", "AoLP error, bottle (°)", "{:.1f}"),
    ("aolp_error_reference_deg", "AoLP error vs the maps (°)", "{:.1f}"),
    ("jump_score", "J", "{:.2f}"),
    ("jump_excess", "Jex", "{:.4f}"),
)


def capture_table(scored: dict[str, dict[str, list[dict]]]) -> str:
    """Markdown table of the runs' full-split points (:func:`capture_curves`' ``table``):
    one row per run and time."""
    head = "| run | minutes | step | " + " | ".join(t for _, t, _ in TABLE_KEYS) + " |"
    rows = [head, "|" + "---|" * (3 + len(TABLE_KEYS))]
    for label, runs in scored.items():
        for p in runs["table"]:
            cells = ["–" if p.get(k) is None else fmt.format(p[k]) for k, _, fmt in TABLE_KEYS]
            rows.append(
                f"| {label} | {p['elapsed'] / 60:.1f} | {p['step']} | " + " | ".join(cells) + " |"
            )
    return "\n".join(rows) + "\n"
