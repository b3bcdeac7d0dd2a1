"""Which experiment a run folder holds: the config as a run saves it (:func:`run_config`:
data paths absolute, so the folder reads the same from any working directory), its
fingerprint (:func:`experiment_fingerprint`, ``train.threads`` aside: how a run ran, not what
it is) and the run manifest ``<run_dir>/.nesp_run.json`` (:func:`write_run_manifest`,
:func:`run_mismatch`; :mod:`nesp_s2l2.io.manifest`)."""

from __future__ import annotations

import os
from pathlib import Path

from nesp_s2l2.io.manifest import fingerprint, mismatch, write_manifest
from nesp_s2l2.train.checkpoints import checkpoint_path, previous_checkpoint_path
from nesp_s2l2.train.config import ExperimentConfig, config_to_dict, save_config
from nesp_s2l2.train.snapshots import snapshot_paths, step_snapshot_paths

__all__ = [
    "RUN_MANIFEST",
    "run_config",
    "experiment_fingerprint",
    "write_run_manifest",
    "run_mismatch",
    "start_run_folder",
]

RUN_MANIFEST = ".nesp_run.json"


def run_config(config: ExperimentConfig) -> ExperimentConfig:
    """``config`` with ``data.root`` and ``data.generate`` made absolute (relative ones are
    taken from the current working directory; absolute ones are kept)."""
    data = config.data
    generate = None if data.generate is None else os.path.abspath(data.generate)
    data = data.model_copy(update={"root": os.path.abspath(data.root), "generate": generate})
    return config.model_copy(update={"data": data})


def experiment_fingerprint(config: ExperimentConfig) -> str:
    """The fingerprint of what ``config`` trains (data paths absolute, ``train.threads``
    aside)."""
    values = config_to_dict(run_config(config))
    values["train"] = {k: v for k, v in values["train"].items() if k != "threads"}
    return fingerprint(values)


def write_run_manifest(run_dir: str | os.PathLike, config: ExperimentConfig) -> None:
    """Record in ``run_dir`` that it holds a run of ``config``."""
    write_manifest(
        Path(run_dir) / RUN_MANIFEST, "nesp-train", experiment=experiment_fingerprint(config)
    )


def run_mismatch(run_dir: str | os.PathLike, config: ExperimentConfig) -> str | None:
    """Why ``run_dir`` does not hold a run of ``config``, or None when it does."""
    return mismatch(Path(run_dir) / RUN_MANIFEST, experiment=experiment_fingerprint(config))


def start_run_folder(run_dir: str | os.PathLike, config: ExperimentConfig, fresh: bool) -> None:
    """Write ``config.yaml`` and the run manifest; a ``fresh`` run also removes what an
    earlier run left there (log, metrics, checkpoints, snapshots), so nothing of it is
    reused or resumed."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    save_config(config, run_dir / "config.yaml")
    write_run_manifest(run_dir, config)
    if fresh:
        old = (run_dir / "train_log.jsonl", run_dir / "metrics.json")
        for path in (*old, checkpoint_path(run_dir), previous_checkpoint_path(run_dir)):
            path.unlink(missing_ok=True)
        for path in (*snapshot_paths(run_dir), *step_snapshot_paths(run_dir)):
            path.unlink()
