"""Spectral evidence (docs/spectral.md): wavelength-conditioned S2L2 and Duff fields side by
side, held-out wavelengths, and λ-conditioned against band-as-channel fields at equal time.

:func:`run_spectral_evidence` on a spectral dataset (default: the 21-band seam scene
``configs/data/spectral_seam.yaml`` through ``configs/experiments/spectral_seam.yaml``):

1. trains, as ``nesp-train`` subprocesses side by side (one CPU thread each; a finished run of
   the same config is reused), for each head:
   - ``lambda_<head>``: λ-conditioned (``model.spectral``) on every band;
   - ``channels_<head>``: band-as-channel (one head channel per band) on every band, the same
     wall-clock budget;
   - ``heldout_<head>``: λ-conditioned on every other band (the even ones), scored at the others;
   - ``channels_even_<head>``: band-as-channel on the even bands, whose images are linearly
     interpolated in λ to the odd bands (the only way such a model reaches a band it lacks);
2. scores the test split per band (``per_channel``); the held-out runs also at their training
   bands, and linear interpolation of the ground truth itself between the even bands (how far
   a perfect channel model interpolated in λ gets);
3. writes ``summary.json`` / ``summary.md`` (every table) and the figures
   ``spectral_bands.png`` (per-band s0 PSNR, Stokes PSNR, J, Jex), ``spectral_time.png``
   (held-out-view PSNR against training seconds, λ-conditioned against band-as-channel),
   ``spectral_pixels.png`` (DoP and AoLP spectra at a few pixels: ground truth, both λ heads
   at every 5 nm, both band-as-channel heads at their bands) and ``spectral_seam.png`` (the
   seam figure of one band).
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.spectral import band_name, select_bands
from nesp_s2l2.data.types import View
from nesp_s2l2.eval.report import metrics_table
from nesp_s2l2.eval.seam import pick_view, seam_column
from nesp_s2l2.eval.views import ViewScorer, evaluate_views, render_view
from nesp_s2l2.experiments.seam_figure import seam_figure
from nesp_s2l2.fields.heads import singular_set
from nesp_s2l2.io.atomic import save_figure_atomic, write_json_atomic, write_text_atomic
from nesp_s2l2.stokes import aolp, degree_of_polarization
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.parallel import TrainJob, train_in_subprocesses
from nesp_s2l2.train.runs import load_run, run_is_finished

__all__ = [
    "EvidenceRun",
    "evidence_runs",
    "interpolate_bands",
    "run_spectral_evidence",
    "TABLE_METRICS",
]

TABLE_METRICS = (
    "s0_psnr",
    "stokes_psnr",
    "s1_rmse",
    "s2_rmse",
    "s3_rmse",
    "band_rmse",
    "jump_score",
    "jump_excess",
    "gt_jump_score",
    "train_seconds",
    "steps",
    "samples_per_second",
)
HEAD_LABEL = {"s2l2": "S2L2", "duff": "Duff"}


@dataclass
class EvidenceRun:
    """One training run of the evidence: ``<out>/runs/<name>``."""

    name: str
    head: str
    kind: str  # lambda | channels | heldout | channels_even
    overrides: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        what = {
            "lambda": "λ-conditioned",
            "channels": "band-as-channel",
            "heldout": "λ-conditioned, even bands",
            "channels_even": "band-as-channel, even bands",
        }[self.kind]
        return f"{HEAD_LABEL.get(self.head, self.head)} {what}"


def _nm_list(values: list[float]) -> str:
    return "[" + ", ".join(band_name(v) for v in values) + "]"


def evidence_runs(bands_nm: list[float], heads: tuple[str, ...]) -> list[EvidenceRun]:
    """The runs of the evidence for a dataset's bands (module docstring)."""
    even, odd = _nm_list(bands_nm[::2]), _nm_list(bands_nm[1::2])
    runs = []
    for kind, extra in (
        ("lambda", ["model.spectral=true"]),
        ("channels", ["model.spectral=false"]),
        ("heldout", ["model.spectral=true", f"data.bands_nm={even}", f"eval.bands_nm={odd}"]),
        ("channels_even", ["model.spectral=false", f"data.bands_nm={even}"]),
    ):
        for head in heads:
            name = f"{kind}_{head}"
            runs.append(
                EvidenceRun(
                    name, head, kind, [f"model.head={head}", f"name=spectral_{name}", *extra]
                )
            )
    return runs


def interpolate_bands(
    stokes: torch.Tensor, from_nm: list[float], to_nm: list[float]
) -> torch.Tensor:
    """Linear interpolation in the wavelength of ``(H, W, K, 4)`` camera-frame Stokes at
    ``from_nm`` (increasing) to ``(H, W, len(to_nm), 4)`` at ``to_nm`` (clamped at the ends).
    Valid per pixel: both bands' Stokes are in the same frame of the same ray, and a convex
    combination of physical Stokes vectors is physical."""
    src = torch.tensor(from_nm, dtype=torch.float64)
    out = []
    for w in to_nm:
        j = int(
            torch.searchsorted(src, torch.tensor(w, dtype=torch.float64)).clamp(1, len(src) - 1)
        )
        t = float(((w - src[j - 1]) / (src[j] - src[j - 1])).clamp(0.0, 1.0))
        out.append((1 - t) * stokes[:, :, j - 1] + t * stokes[:, :, j])
    return torch.stack(out, dim=2)


def _view_directions(view: View) -> torch.Tensor:
    return view_rays(view).directions.reshape(view.height, view.width, 3)


def _score_interpolated(
    views_odd: list[View],
    predictions: list[torch.Tensor],
    even: list[float],
    odd: list[float],
    singular: str,
    band_degrees: float,
) -> dict:
    """Metrics at the odd bands of even-band images interpolated in λ (ground truth or a
    band-as-channel model's renders, ``predictions`` per view ``(H, W, K_even, 4)``)."""
    scorer = ViewScorer(singular, band_degrees, [band_name(w) for w in odd])
    for view, pred in zip(views_odd, predictions, strict=True):
        scorer.add(view, interpolate_bands(pred, even, odd).float(), _view_directions(view))
    return scorer.result()


BAND_METRICS = (
    ("s0_psnr", "s0 PSNR (dB)", "{:.2f}"),
    ("stokes_psnr", "Stokes PSNR (dB)", "{:.2f}"),
    ("jump_score", "J", "{:.2f}"),
    ("jump_excess", "Jex", "{:.3f}"),
)


def _band_rows(results: dict[str, dict], bands: list[str]) -> str:
    """Markdown: one row per band; per run, s0 PSNR, Stokes PSNR, J and Jex of that band."""
    names = list(results)
    cols = [f"{n}: {label}" for n in names for _, label, _ in BAND_METRICS]
    lines = ["| band (nm) | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for b in bands:
        cells = []
        for n in names:
            m = results[n].get("per_channel", {}).get(b)
            for key, _, fmt in BAND_METRICS:
                value = None if m is None else m[key]
                cells.append("–" if value is None else fmt.format(value))
        if any(c != "–" for c in cells):
            lines.append(f"| {b} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _curves(run_dir: Path) -> tuple[list[float], list[float], list[float]]:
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


def _plot_bands(results: dict[str, dict], runs: dict[str, EvidenceRun], path: Path) -> None:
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


def _plot_time(run_dirs: dict[str, Path], runs: dict[str, EvidenceRun], path: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for name, run_dir in run_dirs.items():
        run = runs[name]
        t, s0, st = _curves(run_dir)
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


def _pick_pixels(gt: np.ndarray, directions: torch.Tensor, count: int = 3) -> list[tuple]:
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


def _plot_pixels(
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


def run_spectral_evidence(
    out: str | Path = "results/spectral",
    config: str = "configs/experiments/spectral_seam.yaml",
    heads: tuple[str, ...] = ("s2l2", "duff"),
    overrides: tuple[str, ...] = (),
    jobs: int = 2,
    progress: bool = True,
    figure_dir: str | Path | None = None,
    fine_step_nm: float = 5.0,
) -> dict:
    """Train (or reuse), score and chart the spectral evidence (module docstring); returns
    the summary written to ``<out>/summary.json``. ``figure_dir``: copy the figures there."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = load_config(config, list(overrides))
    dataset = prepare_dataset(base.data)
    bands = dataset.wavelengths_nm
    if bands is None or len(bands) < 3:
        raise ValueError(f"{base.data.root}: the evidence needs a spectral dataset of >= 3 bands")
    runs = {r.name: r for r in evidence_runs(bands, heads)}
    todo = []
    for run in runs.values():
        ov = [*overrides, *run.overrides]
        if not run_is_finished(load_config(config, ov), out / "runs" / run.name):
            todo.append(TrainJob(run.name, config, out / "runs" / run.name, ov))
    train_in_subprocesses(todo, jobs, progress)

    even, odd = bands[::2], bands[1::2]
    split = base.data.eval_split
    band_deg = base.eval.band_degrees
    results = {n: json.loads((out / "runs" / n / "metrics.json").read_text()) for n in runs}
    models = {n: load_run(out / "runs" / n, "cpu", dataset)[1] for n in runs}
    odd_views = select_bands(dataset, odd, "odd bands").splits[split]
    even_views = select_bands(dataset, even, "even bands").splits[split]

    # held-out: the λ runs at their own (even) bands; band-as-channel and ground truth
    # interpolated in λ from the even bands to the odd ones
    heldout: dict[str, dict] = {}
    for head in heads:
        model = models[f"heldout_{head}"]
        heldout[f"{HEAD_LABEL[head]} λ, held-out bands"] = results[f"heldout_{head}"]
        heldout[f"{HEAD_LABEL[head]} λ, its training bands"] = evaluate_views(
            model,
            even_views,
            base.eval.chunk,
            band_deg,
            "cpu",
            wavelengths_nm=even,
            channel_names=[band_name(w) for w in even],
        )
        ch = models[f"channels_even_{head}"]
        preds = [render_view(ch, v, base.eval.chunk)["stokes"] for v in even_views]
        heldout[f"{HEAD_LABEL[head]} channels + λ interpolation"] = _score_interpolated(
            odd_views, preds, even, odd, singular_set(head), band_deg
        )
    gt_even = [torch.as_tensor(v.stokes, dtype=torch.float32) for v in even_views]
    heldout["ground truth interpolated in λ"] = _score_interpolated(
        odd_views, gt_even, even, odd, "duff_plane", band_deg
    )

    main = {runs[n].label: results[n] for n in runs if runs[n].kind in ("lambda", "channels")}
    cost = {
        runs[n].label: {
            "parameters": results[n].get("parameters"),
            "flops_per_sample": results[n].get("flops_per_sample"),
            "head_outputs": models[n].head.num_outputs,
            "steps": results[n].get("steps"),
            "samples_per_second": results[n].get("samples_per_second"),
            "train_seconds": results[n].get("train_seconds"),
        }
        for n in runs
        if runs[n].kind in ("lambda", "channels")
    }
    names = [band_name(b) for b in bands]
    md = [
        f"# Spectral evidence ({dataset.root}: {len(bands)} bands {names[0]}–{names[-1]} nm, "
        f"split {split!r}, {len(dataset.splits[split])} views)",
        "",
        "## All bands: λ-conditioned and band-as-channel, S2L2 and Duff (pooled over bands)",
        "",
        metrics_table(main, TABLE_METRICS, markdown=True),
        "",
        "## Cost",
        "",
        "| run | head outputs | parameters | FLOPs / sample | steps | samples / s |",
        "|---|---:|---:|---:|---:|---:|",
        *[
            f"| {k} | {v['head_outputs']} | {v['parameters']} | {v['flops_per_sample']} | "
            f"{v['steps']} | {v['samples_per_second']:.3g} |"
            for k, v in cost.items()
        ],
        "",
        "## Per band (λ-conditioned and band-as-channel)",
        "",
        _band_rows(main, names),
        "",
        "## Held-out wavelengths: trained on " + _nm_list(even) + ", scored at " + _nm_list(odd),
        "",
        metrics_table(
            heldout,
            (
                "s0_psnr",
                "stokes_psnr",
                "s1_rmse",
                "s2_rmse",
                "s3_rmse",
                "jump_score",
                "jump_excess",
            ),
            markdown=True,
        ),
        "",
        _band_rows(heldout, names),
        "",
    ]
    write_text_atomic(out / "summary.md", "\n".join(md))

    # figures
    figs = out / "figures"
    figs.mkdir(exist_ok=True)
    _plot_bands(
        {**main, **{k: v for k, v in heldout.items() if "held-out" in k}},
        {
            **{runs[n].label: runs[n] for n in runs},
            **{f"{HEAD_LABEL[h]} λ, held-out bands": runs[f"heldout_{h}"] for h in heads},
        },
        figs / "spectral_bands.png",
    )
    _plot_time(
        {n: out / "runs" / n for n in runs if runs[n].kind in ("lambda", "channels")},
        runs,
        figs / "spectral_time.png",
    )
    test_views = dataset.splits[split]
    view = test_views[pick_view(test_views)]
    gt = np.asarray(view.stokes, dtype=np.float32)
    directions = _view_directions(view)
    fine = list(np.arange(bands[0], bands[-1] + 1e-9, fine_step_nm))
    renders = {}
    for n, run in runs.items():
        if run.kind == "lambda":
            image = render_view(models[n], view, wavelengths_nm=fine)["stokes"].numpy()
            renders[n] = (fine, image)
        elif run.kind == "channels":
            renders[n] = (bands, render_view(models[n], view)["stokes"].numpy())
    pixels = _pick_pixels(gt, directions)
    _plot_pixels(gt, bands, renders, runs, pixels, figs / "spectral_pixels.png")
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
    summary = {
        "dataset": dataset.root,
        "bands_nm": bands,
        "even_nm": even,
        "odd_nm": odd,
        "runs": {n: {"label": r.label, "overrides": r.overrides} for n, r in runs.items()},
        "main": main,
        "cost": cost,
        "heldout": heldout,
        "pixel_view": view.name,
        "pixels": pixels,
    }
    write_json_atomic(out / "summary.json", summary)
    if figure_dir is not None:
        Path(figure_dir).mkdir(parents=True, exist_ok=True)
        for f in figs.glob("*.png"):
            shutil.copyfile(f, Path(figure_dir) / f.name)
    print("\n".join(md))
    return summary
