"""What a run is scored on and what ``metrics.json`` holds: the eval split's views at the
evaluation wavelengths (:func:`eval_split`), and the held-out metrics with the run's timing,
size and the callbacks' measurements (:func:`run_metrics`)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from nesp_s2l2.data.spectral import select_bands
from nesp_s2l2.data.types import PolarDataset, View
from nesp_s2l2.eval.views import evaluate_views
from nesp_s2l2.model import PolarRadianceModel
from nesp_s2l2.train.config import ExperimentConfig

__all__ = ["EvalSplit", "eval_split", "quick_metrics", "run_metrics"]


@dataclass
class EvalSplit:
    """The views a run is scored on (holding just the evaluation bands), the wavelengths a
    spectral model renders them at (None otherwise) and the channel names of per-band metrics
    (None for a colour dataset)."""

    views: list[View]
    wavelengths_nm: list[float] | None
    channel_names: list[str] | None


def eval_split(
    config: ExperimentConfig,
    dataset: PolarDataset,
    spectral: bool,
    train_wavelengths: list[float] | None,
) -> EvalSplit:
    """``data.eval_split``'s views (at most ``eval.max_views``); a spectral model's at
    ``eval.bands_nm`` (default: the training bands)."""
    lam = list(config.eval.bands_nm or train_wavelengths) if spectral else None
    if lam is not None:
        dataset = select_bands(dataset, lam, "eval.bands_nm")
    views = dataset.splits.get(config.data.eval_split) or []
    if config.eval.max_views:
        views = views[: config.eval.max_views]
    names = None if dataset.wavelengths_nm is None else dataset.channels
    return EvalSplit(views, lam, names)


def quick_metrics(
    config: ExperimentConfig,
    model: PolarRadianceModel,
    split: EvalSplit,
    device: torch.device,
    progress: bool | None = None,
) -> dict:
    """``s0_psnr`` and ``stokes_psnr`` on the split's first view (the quick evaluations of
    the training log); ``progress``: the render bar (None: on a terminal only, False: none)."""
    m = evaluate_views(
        model,
        split.views[:1],
        config.eval.chunk,
        config.eval.band_degrees,
        device,
        wavelengths_nm=split.wavelengths_nm,
        extrapolate=config.eval.extrapolate,
        progress=progress,
    )
    return {"s0_psnr": m["s0_psnr"], "stokes_psnr": m["stokes_psnr"]}


def run_metrics(
    config: ExperimentConfig,
    model: PolarRadianceModel,
    split: EvalSplit,
    device: torch.device,
    counters: dict,
    train_wavelengths: list[float] | None,
    progress: bool | None = None,
) -> dict:
    """The contents of ``metrics.json``: :func:`nesp_s2l2.eval.views.evaluate_views` on
    ``split`` plus the run's facts. ``counters``: ``steps``, ``elapsed`` (training seconds),
    ``samples`` and ``rays`` (this rank's), ``world_size``, ``losses`` (the logged ones).
    ``progress``: the render bar (None: on a terminal only, False: none)."""
    if not split.views:
        raise ValueError(f"data.eval_split = {config.data.eval_split!r}: no views to evaluate")
    metrics = evaluate_views(
        model,
        split.views,
        config.eval.chunk,
        config.eval.band_degrees,
        device,
        wavelengths_nm=split.wavelengths_nm,
        extrapolate=config.eval.extrapolate,
        channel_names=split.channel_names,
        progress=progress,
    )
    if train_wavelengths is not None:
        metrics["spectral"] = model.spectral
        metrics["train_wavelengths_nm"] = train_wavelengths
        metrics["eval_wavelengths_nm"] = split.wavelengths_nm or train_wavelengths
    elapsed, world = max(counters["elapsed"], 1e-9), counters["world_size"]
    losses = counters["losses"]
    metrics.update(
        {
            "head": config.model.head,
            "name": config.name,
            "steps": counters["steps"],
            "train_seconds": counters["elapsed"],
            "samples_per_second": counters["samples"] * world / elapsed,
            "rays_per_second": counters["rays"] * world / elapsed,
            "samples_per_ray": counters["samples"] / max(counters["rays"], 1),
            "world_size": world,
            "eval_views": len(split.views),
            "eval_split": config.data.eval_split,
            **model.train_stats(),
            "flops_per_sample": model.field.flops_per_sample(),
            "parameters": sum(p.numel() for p in model.parameters()),
            "first_loss": losses[0] if losses else None,
            "final_loss": losses[-1] if losses else None,
            "device": str(device),
        }
    )
    return metrics
