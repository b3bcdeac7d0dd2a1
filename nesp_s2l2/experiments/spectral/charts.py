"""The figures of the spectral evidence: per-band metrics, PSNR against training time, DoP and
AoLP spectra at a few pixels, and the seam figure of one band."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from nesp_s2l2.data.spectral import band_name
from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.eval.seam import pick_view, seam_column
from nesp_s2l2.eval.views import render_view
from nesp_s2l2.experiments.seam_figure import seam_figure
from nesp_s2l2.experiments.spectral.heldout import view_directions
from nesp_s2l2.experiments.spectral.plan import HEAD_LABEL, EvidenceRun
from nesp_s2l2.io.atomic import save_figure_atomic
from nesp_s2l2.model import PolarRadianceModel
from nesp_s2l2.stokes import aolp, degree_of_polarization

__all__ = [
    "curves",
    "plot_bands",
    "plot_time",
    "pick_pixels",
    "plot_pixels",
    "evidence_figures",
]


def curves(run_dir: Path) -> tuple[list[float], list[float], list[float]]:
    """(training seconds, s0 PSNR, Stokes PSNR) of a run's quick evaluations."""
    t, s0, st = [], [], []
    log = run_dir / "train_log.jsonl"
    for line in log.read_text().splitlines() if log.is_file() else []:
        rec = json.loads(line)
        if "eval" in rec and "elapsed" in rec["eval"]:
            t.append(rec["eval"]["elapsed"])
            s0.append(rec["eval"]["s0_psnr"])
            st.append(rec["eval"]["stokes_psnr"])
    return t, s0, st


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


COLOURS = {"s2l2": "tab:blue", "duff": "tab:orange"}


def plot_bands(results: dict[str, dict], runs: dict[str, EvidenceRun], path: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.6))
    keys = (
        ("s0_psnr", "s0 PSNR (dB)"),
        ("stokes_psnr", "Stokes PSNR (dB)"),
        ("jump_score", "jump score J"),
        ("jump_excess", "excess jump Jex"),
    )
    for name, metrics in results.items():
        run = runs[name]
        per = metrics.get("per_channel") or {}
        nm = [float(b) for b in per]
        colour = COLOURS.get(run.head, "k")
        if run.kind == "heldout":  # single points at the bands it never saw
            style, marker, ms, label = "none", "s", 6, f"{HEAD_LABEL[run.head]} λ at held-out bands"
        else:
            style, marker, ms, label = ("-" if run.kind == "lambda" else "--"), "o", 3, run.label
        for ax, (key, title) in zip(axes, keys, strict=True):
            values = [np.nan if per[b][key] is None else per[b][key] for b in per]
            ax.plot(nm, values, linestyle=style, marker=marker, ms=ms, color=colour, label=label)
            ax.set_xlabel("band (nm)")
            ax.set_title(title)
    axes[2].axhline(1.0, color="grey", lw=0.8)
    axes[3].axhline(0.0, color="grey", lw=0.8)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)


def plot_time(run_dirs: dict[str, Path], runs: dict[str, EvidenceRun], path: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for name, run_dir in run_dirs.items():
        run = runs[name]
        t, s0, st = curves(run_dir)
        style = "-" if run.kind == "lambda" else "--"
        for ax, values in zip(axes, (s0, st), strict=True):
            ax.plot(
                t,
                values,
                style,
                marker="o",
                ms=3,
                color=COLOURS.get(run.head, "k"),
                label=run.label,
            )
    for ax, label in zip(axes, ("s0 PSNR (dB)", "Stokes PSNR (dB)"), strict=True):
        ax.set_xlabel("training seconds (one CPU thread)")
        ax.set_ylabel(label + ", test view 0, all bands")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)


def pick_pixels(gt: np.ndarray, directions: torch.Tensor, count: int = 3) -> list[tuple]:
    """(row, col, label) of pixels to show spectra at, from the ground truth only: the
    horizon crossing of the seam column, then the pixels whose DoP changes most over the
    bands (s0 above its median, at least 4 pixels apart)."""
    col = seam_column(directions, gt)
    dz = directions[:, col, 2].numpy()
    rows = np.nonzero(np.diff(np.sign(dz)) != 0)[0]
    row = int(rows[0]) if len(rows) else gt.shape[0] // 2
    picks = [(row, col, "horizon (seam column)")]
    s = torch.as_tensor(gt, dtype=torch.float64)
    dop = degree_of_polarization(s).numpy()  # (H, W, K)
    bright = s[..., 0].mean(-1).numpy() > np.median(s[..., 0].mean(-1).numpy())
    spread = np.where(bright, dop.std(-1), -1.0)
    for idx in np.argsort(spread, axis=None)[::-1]:
        r, c = np.unravel_index(idx, spread.shape)
        if all(abs(r - pr) + abs(c - pc) >= 4 for pr, pc, _ in picks):
            picks.append((int(r), int(c), "largest DoP change over λ"))
        if len(picks) > count:
            break
    return picks


def plot_pixels(
    gt: np.ndarray,
    bands: list[float],
    renders: dict[str, tuple[list[float], np.ndarray]],
    runs: dict[str, EvidenceRun],
    pixels: list[tuple],
    path: Path,
) -> None:
    plt = _plt()
    fig, axes = plt.subplots(2, len(pixels), figsize=(4.2 * len(pixels), 6.2), squeeze=False)
    gt_t = torch.as_tensor(gt, dtype=torch.float64)
    for j, (r, c, label) in enumerate(pixels):
        s = gt_t[r, c]
        gt_aolp = np.degrees(aolp(s).numpy())
        centre = float(np.degrees(np.angle(np.exp(2j * np.radians(gt_aolp)).mean())) / 2)

        def near(a: np.ndarray, centre: float = centre) -> np.ndarray:
            """AoLP (mod 180°) in the 180° window around the ground truth's mean."""
            return (a - centre + 90.0) % 180.0 - 90.0 + centre

        axes[0, j].plot(bands, degree_of_polarization(s).numpy(), "ko", ms=4, label="ground truth")
        axes[1, j].plot(bands, near(gt_aolp), "ko", ms=4, label="ground truth")
        for name, (nm, image) in renders.items():
            run = runs[name]
            p = torch.as_tensor(image[r, c], dtype=torch.float64)
            style = "-" if run.kind == "lambda" else "--"
            kw = dict(color=COLOURS.get(run.head, "k"), label=run.label)
            axes[0, j].plot(nm, degree_of_polarization(p).numpy(), style, **kw)
            axes[1, j].plot(nm, near(np.degrees(aolp(p).numpy())), style, **kw)
        axes[0, j].set_title(f"pixel (row {r}, col {c}): {label}", fontsize=9)
        axes[0, j].set_ylabel("DoP")
        axes[1, j].set_ylabel("AoLP (deg, camera frame, mod 180)")
        axes[1, j].set_xlabel("wavelength (nm)")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)


def evidence_figures(
    figs: Path,
    dataset: PolarDataset,
    split: str,
    runs: dict[str, EvidenceRun],
    run_dirs: dict[str, Path],
    models: dict[str, PolarRadianceModel],
    scored: dict[str, dict],
    heads: tuple[str, ...],
    fine_step_nm: float,
) -> tuple[str, list[tuple]]:
    """Write ``spectral_bands.png``, ``spectral_time.png``, ``spectral_pixels.png`` and
    ``spectral_seam.png`` into ``figs``; returns (the pixel view's name, its pixels).
    ``scored``: metrics by label (the all-band runs and the held-out runs at held-out bands);
    ``runs``, ``run_dirs``, ``models``: by run name."""
    bands = dataset.wavelengths_nm
    figs.mkdir(exist_ok=True)
    plot_bands(
        scored,
        {
            **{runs[n].label: runs[n] for n in runs},
            **{f"{HEAD_LABEL[h]} λ, held-out bands": runs[f"heldout_{h}"] for h in heads},
        },
        figs / "spectral_bands.png",
    )
    plot_time(
        {n: run_dirs[n] for n in runs if runs[n].kind in ("lambda", "channels")},
        runs,
        figs / "spectral_time.png",
    )
    test_views = dataset.splits[split]
    view = test_views[pick_view(test_views)]
    gt = np.asarray(view.stokes, dtype=np.float32)
    directions = view_directions(view)
    fine = list(np.arange(bands[0], bands[-1] + 1e-9, fine_step_nm))
    renders = {}
    for n, run in runs.items():
        if run.kind == "lambda":
            image = render_view(models[n], view, wavelengths_nm=fine)["stokes"].numpy()
            renders[n] = (fine, image)
        elif run.kind == "channels":
            renders[n] = (bands, render_view(models[n], view)["stokes"].numpy())
    pixels = pick_pixels(gt, directions)
    plot_pixels(gt, bands, renders, runs, pixels, figs / "spectral_pixels.png")
    middle = bands[len(bands) // 2]
    k = bands.index(middle)
    seam_renders = {
        runs[n].label: render_view(models[n], view, wavelengths_nm=[middle])
        for n in runs
        if runs[n].kind == "lambda"
    }
    seam_figure(
        seam_renders,
        gt[:, :, k : k + 1],
        figs / "spectral_seam.png",
        f"test view {view.name} at {band_name(middle)} nm (λ-conditioned fields)",
    )
    return view.name, pixels
