"""The whole spectral evidence: plan the runs, reuse or train them side by side, score, write
the tables and the figures (:mod:`nesp_s2l2.experiments.spectral`)."""

from __future__ import annotations

import shutil
from pathlib import Path

from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.experiments.spectral.charts import evidence_figures
from nesp_s2l2.experiments.spectral.heldout import heldout_scores
from nesp_s2l2.experiments.spectral.plan import evidence_runs
from nesp_s2l2.experiments.spectral.tables import summary_markdown
from nesp_s2l2.experiments.study import PlannedRun, run_study
from nesp_s2l2.io.atomic import write_json_atomic, write_text_atomic
from nesp_s2l2.train.config import load_config

__all__ = ["run_spectral_evidence"]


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
    """Train (or reuse), score and chart the spectral evidence
    (:mod:`nesp_s2l2.experiments.spectral`); returns the summary written to
    ``<out>/summary.json``. ``figure_dir``: copy the figures there."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = load_config(config, list(overrides))
    dataset = prepare_dataset(base.data)
    bands = dataset.wavelengths_nm
    if bands is None or len(bands) < 3:
        raise ValueError(f"{base.data.root}: the evidence needs a spectral dataset of >= 3 bands")
    runs = {r.name: r for r in evidence_runs(bands, heads)}
    planned = [
        PlannedRun(n, config, out / "runs" / n, [*overrides, *r.overrides]) for n, r in runs.items()
    ]
    trained = run_study(planned, jobs, progress, device="cpu")
    results = {n: t.metrics for n, t in trained.items()}
    models = {n: t.model for n, t in trained.items()}

    split = base.data.eval_split
    heldout = heldout_scores(
        dataset, models, results, heads, split, base.eval.chunk, base.eval.band_degrees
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
    md = summary_markdown(
        dataset.root, bands, split, len(dataset.splits[split]), main, cost, heldout
    )
    write_text_atomic(out / "summary.md", md)

    figs = out / "figures"
    view_name, pixels = evidence_figures(
        figs,
        dataset,
        split,
        runs,
        {n: t.run_dir for n, t in trained.items()},
        models,
        {**main, **{k: v for k, v in heldout.items() if "held-out" in k}},
        heads,
        fine_step_nm,
    )
    summary = {
        "dataset": dataset.root,
        "bands_nm": bands,
        "even_nm": bands[::2],
        "odd_nm": bands[1::2],
        "runs": {n: {"label": r.label, "overrides": r.overrides} for n, r in runs.items()},
        "main": main,
        "cost": cost,
        "heldout": heldout,
        "pixel_view": view_name,
        "pixels": pixels,
    }
    write_json_atomic(out / "summary.json", summary)
    if figure_dir is not None:
        Path(figure_dir).mkdir(parents=True, exist_ok=True)
        for f in figs.glob("*.png"):
            shutil.copyfile(f, Path(figure_dir) / f.name)
    print(md)
    return summary
