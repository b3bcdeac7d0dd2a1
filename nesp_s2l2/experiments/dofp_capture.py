"""Training through a simulated polarization camera: the DoFP study (perfect against
simulated-camera supervision, and the exposure sweep).

The seam scene (``configs/data/singularity.yaml``) is rendered once (clean Stokes EXRs), then
captured by the simulated mono DoFP sensor (IMX250MZR, :mod:`data_gen.capture`) at several
exposures (``nesp-datagen --renders-from``: the same renders, only the sensor simulated). Each
head is trained with the demo experiment (``configs/experiments/demo.yaml``) on

- ``perfect``: the clean Stokes vectors as a mono sensor would see them (``data.channels:
  [mono]``, the mean of R, G, B; s0–s3, no noise), and
- ``dofp``: the raw mosaics (``data.image_key: raw_file_path``: demosaiced s0, s1, s2 with
  shot/read noise, 12-bit quantization; s3 and saturated pixels masked),

and scored on the clean mono Stokes of the test views (``data.eval_image_key: file_path``).
Runs go through :func:`nesp_s2l2.experiments.study.run_study` (``nesp-train --reuse``
subprocesses: two single-thread runs side by side; finished runs are reused).

Outputs under ``<out>``: ``full/<data>_<head>/`` (the full-budget runs at the realistic
exposure), ``sweep/<data>_<head>/`` (short runs per exposure), ``summary.json``,
``summary.md`` (the side-by-side tables, also over the pixels the capture did not saturate),
``dofp_exposure.png`` (s1/s2 RMSE against exposure)
and ``dofp_seam.png`` (one test view of the DoFP-trained heads, the seam figure).
"""

from __future__ import annotations

import dataclasses
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from nesp_s2l2.data.config import DataConfig
from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.eval.metrics import MetricAccumulator
from nesp_s2l2.eval.report import METRICS, metrics_table
from nesp_s2l2.eval.seam import pick_view
from nesp_s2l2.eval.views import evaluate_views, render_view
from nesp_s2l2.experiments.seam_figure import seam_figure
from nesp_s2l2.experiments.study import PlannedRun, run_study
from nesp_s2l2.io.atomic import save_figure_atomic, write_json_atomic, write_text_atomic
from nesp_s2l2.io.commands import console_script
from nesp_s2l2.train.config import load_config

__all__ = [
    "REALISTIC_EXPOSURE",
    "SWEEP_EXPOSURES",
    "SWEEP_OVERRIDES",
    "STUDY_METRICS",
    "capture_data_config",
    "simulate_capture",
    "StudyRun",
    "study_runs",
    "run_dofp_study",
    "unsaturated_metrics",
    "exposure_figure",
    "capture_error",
]

# I_θ = 1 fills the well: the polarized sky (I_θ up to ≈ 0.77, the 99th percentile of the
# scene's raw pixels) reaches ≈ 80 % of it, the lamp and its glints (0.5 %) saturate.
REALISTIC_EXPOSURE = 1.0
SWEEP_EXPOSURES = (0.001, 0.01, 0.1, 1.0)
# The sweep's short runs: a quarter of the demo's samples per step (512 rays × 32 bins), so a
# 90 s run takes several hundred steps on a shared 2-core CPU (60 s at the demo's settings gave
# 60-130 steps: training error then hides the sensor noise).
SWEEP_OVERRIDES = ("train.batch_rays=512", "sampler.num_samples=32", "sampler.warmup_samples=16")
STUDY_METRICS = (
    "s0_psnr",
    "s1_psnr",
    "s2_psnr",
    "s1_rmse",
    "s2_rmse",
    "s3_rmse",
    "band_rmse",
    "outside_rmse",
    "jump_score",
    "jump_excess",
    "gt_jump_score",
    "steps",
    "train_seconds",
)


def capture_data_config(data_config: str | Path, exposure: float, out_yaml: str | Path) -> Path:
    """Write ``data_config`` with ``capture: {kind: dofp, exposure}`` (the mono sensor's
    default noise) to ``out_yaml``; the rest (the name too: the renders are the same) is
    unchanged."""
    values = yaml.safe_load(Path(data_config).read_text()) or {}
    values["capture"] = {**(values.get("capture") or {}), "kind": "dofp", "exposure": exposure}
    write_text_atomic(out_yaml, yaml.safe_dump(values, sort_keys=False))
    return Path(out_yaml)


def simulate_capture(clean_root: Path, data_yaml: Path, root: Path) -> Path:
    """The capture of ``data_yaml`` at ``root``, made from the renders of ``clean_root``
    (``nesp-datagen --renders-from``); an existing complete one is reused."""
    if (root / "transforms.json").is_file():
        return root
    cmd = [*console_script("nesp-datagen"), "--config", str(data_yaml), "--out", str(root)]
    cmd += ["--renders-from", str(clean_root), "--no-previews", "--quiet"]
    if root.is_dir() and any(root.iterdir()):
        cmd.append("--resume")
    print(f"[dofp-study] {' '.join(cmd)}", flush=True)
    subprocess.run(cmd, check=True)
    return root


@dataclass
class StudyRun:
    """One training run of the study."""

    name: str  # e.g. dofp_s2l2
    head: str
    data: str  # "perfect" or "dofp"
    exposure: float | None
    run_dir: Path
    overrides: list[str]


def _overrides(head: str, name: str, data_root: Path, dofp: bool, seconds: float | None):
    ov = [f"model.head={head}", f"name={name}", f"data.root={data_root}", "data.generate=null"]
    if dofp:
        ov += ["data.image_key=raw_file_path", "data.eval_image_key=file_path"]
    else:
        ov += ["data.channels=[mono]"]
    if seconds is not None:  # a time budget: the demo's step budget lifted
        ov += [f"train.max_seconds={seconds}", "train.steps=100000"]
    return ov


def study_runs(
    out: Path,
    clean_root: Path,
    captures: dict[float, Path],
    heads: tuple[str, ...],
    sweep_seconds: float | None,
    full_exposure: float | None,
) -> tuple[list[StudyRun], list[StudyRun]]:
    """(full-budget runs at ``full_exposure``, short sweep runs per exposure in ``captures``);
    either list is empty when its exposure / seconds is None."""
    full, sweep = [], []
    for head in heads:
        if full_exposure is not None:
            for data, root in (("perfect", clean_root), ("dofp", captures[full_exposure])):
                name = f"{data}_{head}"
                exp = None if data == "perfect" else full_exposure
                ov = _overrides(head, f"dofp_study_{name}", root, data == "dofp", None)
                full.append(StudyRun(name, head, data, exp, out / "full" / name, ov))
        if sweep_seconds is not None:
            name = f"perfect_{head}"
            ov = _overrides(head, f"dofp_sweep_{name}", clean_root, False, sweep_seconds)
            sweep.append(StudyRun(name, head, "perfect", None, out / "sweep" / name, ov))
            for e, root in sorted(captures.items()):
                name = f"e{e:g}_{head}"
                ov = _overrides(head, f"dofp_sweep_{name}", root, True, sweep_seconds)
                sweep.append(StudyRun(name, head, "dofp", e, out / "sweep" / name, ov))
    return full, sweep


def _summary(run: StudyRun, metrics: dict) -> dict:
    return {
        "head": run.head,
        "data": run.data,
        "exposure": run.exposure,
        "run_dir": str(run.run_dir),
        **{k: metrics.get(k) for k in (*STUDY_METRICS, "s3_observed")},
    }


def capture_error(capture_root: Path, split: str = "test") -> dict:
    """The capture's own error: s0..s2 RMSE of the demosaiced raw views of ``split`` against
    their clean mono Stokes, over the pixels it did not saturate (the noise the fields are
    trained on; no training involved)."""
    from nesp_s2l2.data.rays import view_rays

    raw = prepare_dataset(DataConfig(root=str(capture_root), image_key="raw_file_path"))
    clean = prepare_dataset(
        DataConfig(root=str(capture_root), image_key="raw_file_path", eval_image_key="file_path")
    )
    acc = MetricAccumulator()
    for r, c in zip(raw.splits[split], clean.splits[split], strict=True):
        directions = view_rays(c).directions.reshape(c.height, c.width, 3)
        acc.add(r.stokes, c.stokes, directions, r.mask)
    m = acc.result()
    return {k: m[k] for k in ("s0_psnr", "s1_rmse", "s2_rmse", "jump_score")}


def exposure_figure(
    sweep: list[dict],
    path: str | Path,
    seconds: float | None = None,
    captures: dict[float, dict] | None = None,
) -> None:
    """s1 and s2 RMSE (against the clean mono Stokes) of the DoFP-trained heads over the
    exposure, with the same training on perfect Stokes as dashed lines and the capture's own
    error (``captures``: exposure → :func:`capture_error`) in grey."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    heads = sorted({r["head"] for r in sweep}, key=lambda h: (h != "s2l2", h))
    colours = {"s2l2": "tab:blue", "duff": "tab:red"}
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.8), constrained_layout=True)
    for ax, key in zip(axes, ("s1_rmse", "s2_rmse"), strict=True):
        for head in heads:
            colour = colours.get(head)
            pts = sorted(
                (r["exposure"], r[key]) for r in sweep if r["head"] == head and r["data"] == "dofp"
            )
            if pts:
                x, y = zip(*pts, strict=True)
                ax.plot(x, y, "o-", color=colour, label=f"{head}, DoFP capture")
            for r in sweep:
                if r["head"] == head and r["data"] == "perfect" and r[key] is not None:
                    ax.axhline(r[key], ls="--", color=colour, label=f"{head}, perfect Stokes")
        if captures:
            x = sorted(captures)
            y = [captures[e][key] for e in x]
            ax.plot(x, y, "s:", color="grey", label="the capture itself (demosaiced raw)")
        ax.set_xscale("log")
        ax.set_xlabel("exposure (I_θ = 1/exposure fills the 10.5 ke⁻ well)  ← more noise")
        ax.set_ylabel(f"{key.split('_')[0]} RMSE vs clean Stokes")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    budget = f", {seconds:g} s per run" if seconds else ""
    fig.suptitle(f"Seam scene through a simulated IMX250MZR: held-out error vs exposure{budget}")
    save_figure_atomic(fig, path, dpi=120)
    plt.close(fig)


def run_dofp_study(
    out: str | Path = "runs/dofp_study",
    config: str = "configs/experiments/demo.yaml",
    data_config: str = "configs/data/singularity.yaml",
    clean_root: str | Path = "data/singularity",
    capture_root: str | Path = "data/singularity_dofp",
    heads: tuple[str, ...] = ("s2l2", "duff"),
    full_exposure: float | None = REALISTIC_EXPOSURE,
    exposures: tuple[float, ...] = SWEEP_EXPOSURES,
    sweep_seconds: float | None = 90.0,
    jobs: int = 2,
    figure: str | Path | None = None,
    seam_figure_path: str | Path | None = None,
    overrides: tuple[str, ...] = (),
    sweep_overrides: tuple[str, ...] = SWEEP_OVERRIDES,
    progress: bool = True,
) -> dict:
    """Generate the captures, train (or reuse) every run, write the table and the figures;
    returns the summary (``full``, ``sweep``: lists of per-run metrics).

    Args:
        full_exposure: exposure of the full-budget runs (None: none).
        exposures, sweep_seconds: the sweep's exposures and training seconds per run
            (``sweep_seconds`` None: no sweep).
        figure, seam_figure_path: extra copies of the two figures (e.g. under docs/).
        overrides: ``key=value`` overrides of ``config`` for every run.
        sweep_overrides: further overrides of the sweep's short runs.
    """
    out, clean_root = Path(out), Path(clean_root)
    base = load_config(config, [f"data.root={clean_root}", f"data.generate={data_config}"])
    prepare_dataset(base.data)  # renders the clean scene with nesp-datagen when missing
    wanted = set(exposures) if sweep_seconds is not None else set()
    if full_exposure is not None:
        wanted.add(full_exposure)
    captures = {}
    for e in sorted(wanted):
        yaml_path = capture_data_config(data_config, e, out / "data_configs" / f"dofp_e{e:g}.yaml")
        captures[e] = simulate_capture(clean_root, yaml_path, Path(f"{capture_root}_e{e:g}"))
    full, sweep = study_runs(out, clean_root, captures, heads, sweep_seconds, full_exposure)
    for r in full:
        r.overrides = [*overrides, *r.overrides]
    for r in sweep:
        r.overrides = [*overrides, *sweep_overrides, *r.overrides]
    # named by their folder under <out>: a full and a sweep run may share a name
    planned = [
        PlannedRun(r.run_dir.relative_to(out).as_posix(), config, r.run_dir, r.overrides)
        for r in full + sweep
    ]
    collected = run_study(planned, jobs, progress)
    trained = {p.run_dir: collected[p.name] for p in planned}
    summary = {
        "full": [_summary(r, trained[r.run_dir].metrics) for r in full],
        "sweep": [_summary(r, trained[r.run_dir].metrics) for r in sweep],
        "full_exposure": full_exposure,
        "sweep_seconds": sweep_seconds,
        "sweep_overrides": list(sweep_overrides),
        "config": config,
    }
    write_json_atomic(out / "summary.json", summary)
    tables = []
    if full:
        results = {r.name: trained[r.run_dir].metrics for r in full}
        tables.append(f"## Full budget, exposure {full_exposure:g}\n\n")
        tables.append(metrics_table(results, STUDY_METRICS, markdown=True) + "\n")
        print(metrics_table(results, STUDY_METRICS))
        unsaturated = unsaturated_metrics(full, trained, captures[full_exposure])
        summary["full_unsaturated"] = unsaturated
        tables.append("\n" + _unsaturated_table(unsaturated) + "\n")
        print(_unsaturated_table(unsaturated))
        _seam_panel(full, trained, out / "dofp_seam.png", seam_figure_path)
    if sweep:
        results = {r.name: trained[r.run_dir].metrics for r in sweep}
        settings = ", ".join(sweep_overrides) or "the config's settings"
        tables.append(f"\n## Exposure sweep, {sweep_seconds:g} s per run ({settings})\n\n")
        tables.append(metrics_table(results, STUDY_METRICS, markdown=True) + "\n")
        print(metrics_table(results, STUDY_METRICS))
        errors = {e: capture_error(root) for e, root in captures.items()}
        summary["capture_error"] = {f"{e:g}": v for e, v in errors.items()}
        write_json_atomic(out / "summary.json", summary)
        rows = [
            f"| {e:g} | " + " | ".join(f"{v[k]:.4f}" for k in ("s1_rmse", "s2_rmse")) + " |"
            for e, v in sorted(errors.items())
        ]
        tables.append(
            "\nThe capture itself (demosaiced raw test views vs clean, unsaturated pixels):\n\n"
            "| exposure | s1 RMSE | s2 RMSE |\n|---:|---:|---:|\n" + "\n".join(rows) + "\n"
        )
        exposure_figure(summary["sweep"], out / "dofp_exposure.png", sweep_seconds, errors)
        if figure:
            exposure_figure(summary["sweep"], figure, sweep_seconds, errors)
    write_text_atomic(out / "summary.md", "".join(tables))
    print(f"[dofp-study] {out / 'summary.md'}, {out / 'summary.json'}")
    return summary


def unsaturated_metrics(full: list[StudyRun], trained: dict, capture_root: Path) -> dict:
    """s0/s1/s2 PSNR of each full run over the test pixels its capture did not saturate (the
    same pixels for every run): what saturation costs, apart from noise and demosaicing."""
    config = load_config(full[0].run_dir / "config.yaml")
    split = config.data.eval_split
    raw = prepare_dataset(DataConfig(root=str(capture_root), image_key="raw_file_path"))
    clean = prepare_dataset(
        DataConfig(root=str(capture_root), image_key="raw_file_path", eval_image_key="file_path")
    )
    views = [
        dataclasses.replace(c, mask=r.mask)
        for c, r in zip(clean.splits[split], raw.splits[split], strict=True)
    ]
    kept = sum(int(v.mask[..., 0].sum()) for v in views) / sum(
        v.mask[..., 0].numel() for v in views
    )
    out = {}
    for r in full:
        model = trained[r.run_dir].model
        device = next(model.parameters()).device
        m = evaluate_views(model, views, config.eval.chunk, config.eval.band_degrees, device)
        out[r.name] = {k: m[k] for k in ("s0_psnr", "s1_psnr", "s2_psnr")}
        out[r.name]["pixels_kept"] = kept
    return out


def _unsaturated_table(unsaturated: dict) -> str:
    names = list(unsaturated)
    kept = next(iter(unsaturated.values()))["pixels_kept"]
    lines = [
        f"Over the {100 * kept:.1f} % of the test pixels the capture did not saturate:",
        "",
        "| metric | " + " | ".join(names) + " |",
        "|---|" + "---:|" * len(names),
    ]
    for key in ("s0_psnr", "s1_psnr", "s2_psnr"):
        cells = [f"{unsaturated[n][key]:.2f}" for n in names]
        lines.append(f"| {METRICS[key].label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _seam_panel(full: list[StudyRun], trained: dict, path: Path, copy_to) -> None:
    """The seam figure of the DoFP-trained heads on one test view (clean mono ground truth)."""
    dofp = [r for r in full if r.data == "dofp"]
    if not dofp:
        return
    config = load_config(dofp[0].run_dir / "config.yaml")
    views = prepare_dataset(config.data).splits[config.data.eval_split]
    view = views[pick_view(views)]
    renders = {}
    for r in dofp:
        model = trained[r.run_dir].model
        device = next(model.parameters()).device
        renders[f"{r.head} (DoFP)"] = render_view(model, view, config.eval.chunk, device)
    gt = np.asarray(view.stokes, dtype=np.float32)
    title = f"test view {view.name}: heads trained on the simulated DoFP capture"
    for target in filter(None, (path, copy_to)):
        seam_figure(renders, gt, target, title)
