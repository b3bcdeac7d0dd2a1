"""Training the points of a sweep (one study, :func:`~nesp_s2l2.experiments.study.run_study`,
in this process), counting their FLOPs, and writing the sweep's outputs."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.data.rays import split_rays
from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.eval.flops import count_step_flops
from nesp_s2l2.experiments.study import PlannedRun, run_study
from nesp_s2l2.experiments.sweep.points import SweepPoint, expand_points
from nesp_s2l2.experiments.sweep.report import plot_pareto, summary_markdown
from nesp_s2l2.experiments.sweep.results import (
    _num,
    read_results,
    select_defaults,
    write_results_csv,
)
from nesp_s2l2.experiments.sweep.spec import SweepSpec
from nesp_s2l2.io.atomic import write_json_atomic, write_text_atomic
from nesp_s2l2.io.config import config_yaml
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.runs import TrainedRun

__all__ = ["run_point", "run_sweep", "finish_sweep"]


def _point_config(spec: SweepSpec, point: SweepPoint):

    try:
        return load_config(spec.base_config, point.overrides)
    except ValueError as exc:
        raise ValueError(f"{spec.source}: point {point.point_id}: {exc}") from exc


def _load_scene(spec: SweepSpec, name: str, config) -> Any:
    scene = spec.scenes[name]
    if scene.source == "analytic":
        return analytic_scene(size=scene.size)

    return prepare_dataset(config.data)


def _row(point: SweepPoint, config, metrics: dict, flops: dict) -> dict:
    m, t = config.model, config.train
    secs = float(metrics.get("train_seconds") or 0.0)
    total_samples = float(metrics.get("samples_per_second") or 0.0) * secs
    return {
        "point_id": point.point_id,
        "scene": point.scene,
        "head": point.head,
        "seed": point.seed,
        "width": m.width,
        "depth": m.depth,
        "pos_frequencies": m.pos_frequencies,
        "dir_frequencies": m.dir_frequencies,
        "view_width": m.view_width,
        "num_samples": config.sampler.num_samples,
        "batch_rays": t.batch_rays,
        "steps": t.steps,
        "max_seconds": t.max_seconds,
        "steps_done": metrics.get("steps"),
        "train_seconds": secs,
        "flops_per_ray": flops["flops_per_ray"],
        "forward_flops_per_ray": flops["forward_flops_per_ray"],
        "flops_per_sample": flops["flops_per_sample"],
        "samples_per_ray": flops["samples_per_ray"],
        # Training FLOPs: counted FLOPs per network sample × samples evaluated in training.
        "train_flops": flops["flops_per_sample"] * total_samples,
        "samples_per_second": metrics.get("samples_per_second"),
        "rays_per_second": metrics.get("rays_per_second"),
        "parameters": metrics.get("parameters"),
        "s0_psnr": metrics.get("s0_psnr"),
        "stokes_psnr": metrics.get("stokes_psnr"),
        "s1_rmse": metrics.get("s1_rmse"),
        "s2_rmse": metrics.get("s2_rmse"),
        "s3_rmse": metrics.get("s3_rmse"),
        "band_rmse": metrics.get("band_rmse"),
        "outside_rmse": metrics.get("outside_rmse"),
        "jump_score": metrics.get("jump_score"),
        "jump_excess": metrics.get("jump_excess"),
        "gt_jump_score": metrics.get("gt_jump_score"),
        "overrides": " ".join(f"{k}={v}" for k, v in sorted(point.values.items())),
    }


def _point_row(spec: SweepSpec, point: SweepPoint, config, run: TrainedRun, dataset) -> dict:
    """Count the FLOPs of a trained point, write its point.json; returns its row."""
    rays = split_rays(dataset, config.data.train_split)
    g = torch.Generator().manual_seed(12345)
    idx = torch.randperm(len(rays), generator=g)[: spec.flops_rays]
    flops = count_step_flops(run.model, rays.index(idx))
    row = _row(point, config, run.metrics, flops)
    write_json_atomic(run.run_dir / "point.json", row)
    return row


def _planned(spec: SweepSpec, point: SweepPoint, out: Path, dataset) -> PlannedRun:
    """The point as a run of the sweep's study: ``<out>/points/<point id>``."""
    run_dir = out / "points" / point.point_id
    return PlannedRun(point.point_id, spec.base_config, run_dir, point.overrides, dataset)


def run_point(spec: SweepSpec, point: SweepPoint, out: Path, dataset=None) -> dict:
    """Train one point (or resume/reuse its run), count its FLOPs, write point.json."""

    config = _point_config(spec, point)
    if dataset is None:
        dataset = _load_scene(spec, point.scene, config)
    run = run_study([_planned(spec, point, out, dataset)], progress=False)[point.point_id]
    return _point_row(spec, point, config, run, dataset)


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike,
    progress: bool = True,
    max_points: int | None = None,
) -> list[dict]:
    """Train every unfinished point of ``spec`` into ``out``; write results.csv, pareto.png,
    selection.json, summary.md (also when nothing was left to train). Returns the rows."""

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    points = expand_points(spec)
    configs = {p.point_id: _point_config(spec, p) for p in points}  # validate all first
    write_text_atomic(out / "spec.yaml", config_yaml(spec))
    todo = [p for p in points if not (out / "points" / p.point_id / "point.json").is_file()]
    if max_points is not None:
        todo = todo[:max_points]
    done_before = len(points) - len([p for p in points if p in todo])
    if progress and done_before:
        tqdm.write(f"[sweep] {done_before} of {len(points)} points already finished, skipped")
    datasets: dict[str, Any] = {}
    planned: list[PlannedRun] = []
    for point in todo:
        config = configs[point.point_id]
        scene = spec.scenes[point.scene]
        key = point.scene if scene.source == "analytic" else f"{point.scene}:{config.data.root}"
        if key not in datasets:
            datasets[key] = _load_scene(spec, point.scene, config)
        planned.append(_planned(spec, point, out, datasets[key]))
    by_id = {p.point_id: p for p in todo}
    started = [time.perf_counter()]

    def record(planned_run: PlannedRun, run: TrainedRun) -> None:
        point = by_id[planned_run.name]
        row = _point_row(spec, point, configs[point.point_id], run, planned_run.dataset)
        if progress:
            tqdm.write(
                f"[sweep] {point.point_id}: s0 PSNR {_num(row['s0_psnr']):.2f} dB, "
                f"{_num(row['flops_per_ray']):.3g} FLOPs/ray, {row['train_seconds']:.1f} s "
                f"train ({time.perf_counter() - started[0]:.1f} s total)"
            )
        finish_sweep(spec, out, points)
        started[0] = time.perf_counter()

    run_study(planned, progress=progress, on_run=record, desc=f"sweep {spec.name}")
    return finish_sweep(spec, out, points)


def finish_sweep(spec: SweepSpec, out: Path, points: list[SweepPoint]) -> list[dict]:
    """Collect finished points into results.csv, selection.json, summary.md, pareto.png."""
    rows = read_results(out, points)
    write_results_csv(rows, out / "results.csv")
    selection = select_defaults(rows, spec.select_tolerance_db)
    write_json_atomic(out / "selection.json", selection)
    write_text_atomic(out / "summary.md", summary_markdown(spec, rows, selection))
    if rows:
        plot_pareto(rows, out / "pareto.png", selection)
    return rows
