"""The one way to get a trained run: reuse a finished run of exactly this config, resume an
interrupted one, or train from scratch. Every experiment (seam demo through ``nesp-train
--reuse``, sweeps, world poses, camera motion) goes through :func:`train_or_reuse`."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.model import PolarRadianceModel
from nesp_s2l2.train.callbacks import Measurement
from nesp_s2l2.train.checkpoints import (
    checkpoint_path,
    load_run_checkpoint,
    previous_checkpoint_path,
)
from nesp_s2l2.train.config import ExperimentConfig, load_config
from nesp_s2l2.train.devices import resolve_device
from nesp_s2l2.train.experiment import model_of
from nesp_s2l2.train.identity import experiment_fingerprint, run_mismatch
from nesp_s2l2.train.trainer import Trainer

__all__ = [
    "TrainedRun",
    "same_experiment",
    "run_is_finished",
    "train_or_reuse",
    "load_run",
    "load_trained_model",
]


@dataclass
class TrainedRun:
    """A finished run folder: its ``metrics.json`` contents and the trained model (eval mode)."""

    run_dir: Path
    metrics: dict
    model: PolarRadianceModel
    reused: bool  # True: nothing was trained in this call


def same_experiment(a: ExperimentConfig, b: ExperimentConfig) -> bool:
    """True when two configs describe the same training (``train.threads`` aside; relative
    data paths are taken from the current working directory)."""
    return experiment_fingerprint(a) == experiment_fingerprint(b)


def run_is_finished(config: ExperimentConfig, run_dir: str | os.PathLike) -> bool:
    """``run_dir`` holds a finished run (``metrics.json``) of exactly ``config`` (its run
    manifest, :mod:`nesp_s2l2.train.identity`)."""
    run_dir = Path(run_dir)
    return (run_dir / "metrics.json").is_file() and run_mismatch(run_dir, config) is None


def _resumable(config: ExperimentConfig, run_dir: Path) -> bool:
    """An interrupted run of ``config`` is in ``run_dir`` (a checkpoint and its manifest)."""
    paths = (checkpoint_path(run_dir), previous_checkpoint_path(run_dir))
    has_checkpoint = any(p.is_file() for p in paths)
    return has_checkpoint and run_mismatch(run_dir, config) is None


def train_or_reuse(
    config: ExperimentConfig,
    run_dir: str | os.PathLike,
    dataset: PolarDataset | None = None,
    progress: bool = False,
    retrain: bool = False,
    measurements: list[Measurement] | None = None,
) -> TrainedRun:
    """Reuse, resume or train the run of ``config`` in ``run_dir``.

    - a finished run of exactly this config (``train.threads`` aside) is reused: its metrics
      are read and its model loaded, nothing is trained (unless ``retrain``);
    - an interrupted run of this config (a checkpoint, no ``metrics.json``) is resumed;
    - otherwise the run is trained from scratch (a run of another config there is replaced).

    Args:
        dataset: an already loaded dataset (default: ``config.data``).
        progress: the trainer's progress bar.
        measurements: the trainer's measurements (default: those the config asks for).
    """
    run_dir = Path(run_dir)
    if not retrain and run_is_finished(config, run_dir):
        _, model = load_trained_model(run_dir, config.train.device)
        metrics = json.loads((run_dir / "metrics.json").read_text())
        return TrainedRun(run_dir, metrics, model, reused=True)
    resume = not retrain and _resumable(config, run_dir)
    trainer = Trainer(
        config, run_dir, dataset, resume=resume, progress=progress, measurements=measurements
    )
    metrics = trainer.train() if trainer.progress() < 1.0 else trainer.finish()
    return TrainedRun(run_dir, metrics, trainer.model.eval(), reused=False)


def load_trained_model(
    run_dir: str | os.PathLike, device: str | None = None
) -> tuple[ExperimentConfig, PolarRadianceModel]:
    """(config, trained model in eval mode) of a run folder written by :class:`Trainer`;
    the dataset is not needed (the checkpoint holds the scene box and channel count). A
    damaged ``last.pt`` falls back to ``previous.pt`` with a warning.

    Args:
        device: override of ``train.device`` (default: the config's, ``auto``: CUDA if present).
    """
    run_dir = Path(run_dir)
    if not (run_dir / "config.yaml").is_file():
        raise FileNotFoundError(f"{run_dir}: not a run folder (no config.yaml)")
    config = load_config(run_dir / "config.yaml")
    dev = resolve_device(device or config.train.device)
    state, _ = load_run_checkpoint(run_dir, map_location=dev)
    wavelengths = state.get("wavelengths_nm")
    model = model_of(config, state["scene_bbox"], int(state["channels"]), wavelengths).to(dev)
    model.load_state_dict(state["model"])
    return config, model.eval()


def load_run(
    run_dir: str | os.PathLike, device: str | None = None, dataset: PolarDataset | None = None
) -> tuple[ExperimentConfig, PolarRadianceModel, PolarDataset]:
    """(config, trained model in eval mode, dataset) of a run folder written by :class:`Trainer`.

    Args:
        device: override of ``train.device`` (default: the config's, ``auto``: CUDA if present).
        dataset: an already loaded dataset (default: ``config.data``).
    """
    config, model = load_trained_model(run_dir, device)
    return config, model, dataset if dataset is not None else prepare_dataset(config.data)
