"""The radiance-field seam demo: dataset → train heads → render → side-by-side table + figure.

:func:`run_rf_demo` (the command line is ``nesp-s2l2 rf-demo``, :mod:`nesp_s2l2.cli.rf_demo`):

1. loads the default dataset (``configs/data/singularity.yaml``), generating it with
   ``nesp-datagen`` (a subprocess) when it is missing;
2. trains each head with the demo experiment (``configs/experiments/demo.yaml``) into
   ``<out>/<head>/``, side by side, with a live progress bar per head (a finished run of the
   same config is reused unless ``retrain``; :func:`nesp_s2l2.experiments.study.run_study`);
3. renders the test split of each run into ``<out>/<head>/render_test/`` (EXR, PNGs, metrics);
4. prints a side-by-side metrics table, writes ``<out>/summary.json`` / ``summary.md``, and
   saves ``<out>/rf_demo.png`` (:func:`nesp_s2l2.experiments.seam_figure.seam_figure`).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.eval.export import render_split
from nesp_s2l2.eval.report import metrics_table
from nesp_s2l2.eval.seam import pick_view
from nesp_s2l2.eval.views import render_view
from nesp_s2l2.experiments.seam_figure import seam_figure
from nesp_s2l2.experiments.study import PlannedRun, run_study
from nesp_s2l2.io.atomic import write_json_atomic, write_text_atomic
from nesp_s2l2.train.config import load_config

__all__ = ["DEFAULT_HEADS", "ALL_HEADS", "run_rf_demo"]

DEFAULT_HEADS = ("s2l2", "duff")
ALL_HEADS = ("s2l2", "duff", "duff_linear", "theta_phi")


def _head_overrides(head: str) -> list[str]:
    return [f"model.head={head}", f"name=rf_demo_{head}"]


def run_rf_demo(
    out: str | Path = "runs/rf_demo",
    config: str = "configs/experiments/demo.yaml",
    heads: tuple[str, ...] = DEFAULT_HEADS,
    overrides: tuple[str, ...] = (),
    retrain: bool = False,
    view_index: int | None = None,
    figure: str | Path | None = None,
    jobs: int = 2,
    progress: bool = True,
) -> dict[str, dict]:
    """Train (or reuse), render and compare ``heads``; returns ``{head: metrics}``.

    Heads train as ``nesp-train`` subprocesses, ``jobs`` at a time with one CPU thread each
    (``train.threads=1``; on a 2-core CPU two single-thread runs side by side use the cores
    better than two-thread runs one after the other). On CUDA, use ``jobs=1``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = load_config(config, list(overrides))
    dataset = prepare_dataset(base.data)
    test_views = dataset.splits[base.data.eval_split]
    if view_index is None:
        view_index = pick_view(test_views)
    view = test_views[min(view_index, len(test_views) - 1)]

    planned = [
        PlannedRun(head, config, out / head, [*overrides, *_head_overrides(head)]) for head in heads
    ]
    trained = run_study(planned, jobs, progress, retrain, announce="rf-demo")

    results: dict[str, dict] = {}
    renders: dict[str, dict] = {}
    for head, run in trained.items():
        cfg = load_config(run.run_dir / "config.yaml")
        device = next(run.model.parameters()).device
        render_split(
            run.model,
            dataset,
            base.data.eval_split,
            run.run_dir / "render_test",
            cfg.eval.chunk,
            cfg.eval.band_degrees,
            True,
            device,
        )
        results[head] = run.metrics
        renders[head] = render_view(run.model, view, cfg.eval.chunk, device)
    print()
    print(metrics_table(results))
    write_json_atomic(out / "summary.json", results)
    write_text_atomic(out / "summary.md", metrics_table(results, markdown=True) + "\n")
    fig_path = out / "rf_demo.png"
    seam_figure(
        renders,
        np.asarray(view.stokes, dtype=np.float32),
        fig_path,
        f"test view {view.name} — Duff seam where the rays cross the world xy-plane",
    )
    if figure:
        shutil.copyfile(fig_path, figure)
    print(f"\n[rf-demo] table: {out / 'summary.md'}; figure: {fig_path}")
    return results
