"""Making or checking a run's dataset, then loading it: ``data.root``, generated first with
``nesp-datagen`` (a subprocess: the library never imports Mitsuba) when it is missing and
``data.generate`` names a dataset config. A folder nesp-datagen made from another version of
that config is refused: its manifest (:data:`nesp_s2l2.io.manifest.DATASET_MANIFEST`) records
the fingerprint of the YAML and overrides it was made from (:func:`source_fingerprint`), and
the YAML's fingerprint now is compared with it — no subprocess, no Mitsuba."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

import torch

from nesp_s2l2.data.config import DataConfig
from nesp_s2l2.data.formats import AUTO, READERS, detect_format, load_dataset
from nesp_s2l2.data.training_set import as_training_set
from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.data.world import apply_world
from nesp_s2l2.io.commands import console_script
from nesp_s2l2.io.manifest import DATASET_MANIFEST, mismatch, source_fingerprint

__all__ = ["prepare_dataset", "reader_options_of", "stale_dataset_reason"]

# torchrun's variables: nesp-datagen would render only its shard of the views under them
_DIST_VARS = (
    "RANK",
    "WORLD_SIZE",
    "LOCAL_RANK",
    "LOCAL_WORLD_SIZE",
    "GROUP_RANK",
    "ROLE_RANK",
    "ROLE_WORLD_SIZE",
    "MASTER_ADDR",
    "MASTER_PORT",
)


def stale_dataset_reason(root: str | os.PathLike, generate: str | os.PathLike) -> str | None:
    """Why the nesp-datagen folder ``root`` was not made from the dataset config ``generate``
    as it reads now (e.g. a value changed since), or None when it was; None as well for a
    folder nesp-datagen did not make (no manifest: never second-guessed)."""
    root = Path(root)
    if not (root / DATASET_MANIFEST).is_file():
        return None
    return mismatch(root / DATASET_MANIFEST, source=source_fingerprint(generate))


def _generate(root: Path, generate: str) -> None:
    """Run ``nesp-datagen --config generate --out root`` (not as a shard of this job)."""
    cmd = [*console_script("nesp-datagen"), "--config", generate, "--out", str(root)]
    print(f"[nesp-train] generating the dataset: {' '.join(cmd)}", flush=True)
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in _DIST_VARS and not k.startswith("TORCHELASTIC_")
    }
    done = subprocess.run(cmd, env=env)  # its progress bar and errors go to the terminal
    if done.returncode != 0:
        raise ValueError(
            f"data.generate = {generate!r}: nesp-datagen could not make {root} (exit status "
            f"{done.returncode}; its message is above)"
        )


def reader_options_of(data: DataConfig) -> dict[str, Any]:
    """The reader options of ``data`` (``data.format_options`` and, where they are not the
    defaults, the transforms-JSON keys ``image_key``, ``eval_image_key``, ``sensor``)."""
    options: dict[str, Any] = dict(data.format_options)
    if data.image_key != "file_path":
        options["image_key"] = data.image_key
    if data.eval_image_key not in (None, data.image_key):
        options.update(eval_image_key=data.eval_image_key, train_split=data.train_split)
    if data.sensor is not None:
        options["raw_pattern"] = data.sensor
    return options


def prepare_dataset(data: DataConfig, rank: int = 0) -> PolarDataset:
    """The dataset a run trains on: ``data.root`` read once (:func:`nesp_s2l2.data.load_dataset`
    with :func:`reader_options_of`), turned into the world ``data.world`` names
    (:func:`nesp_s2l2.data.world.apply_world`; nothing for ``as_read``), as a training set
    (:func:`as_training_set`). A declared ``data.format`` that the folder does not hold is
    refused first; a folder with no dataset is made with ``nesp-datagen`` from ``data.generate``
    (a subprocess: no Mitsuba here), one made from another version of it refused
    (:func:`stale_dataset_reason`)."""
    root = Path(data.root)
    try:
        detected: str | None = detect_format(root)
    except FileNotFoundError:  # no folder, or no dataset in it
        detected = None
    if detected is not None and data.format not in (AUTO, detected):
        if not READERS[data.format].detect(root):
            raise ValueError(
                f"data.format = {data.format!r} does not match data.root = {str(root)!r}: the "
                f"folder holds no {data.format} layout (it holds {detected!r}; docs/formats.md)"
            )
    if detected is not None and data.generate is not None:
        reason = stale_dataset_reason(root, data.generate)
        if reason is not None:
            raise ValueError(
                f"data.root = {str(root)!r} does not match data.generate = {data.generate!r}: "
                f"{reason}. Delete {root} to generate it again, or set data.root to another "
                "folder"
            )
    if detected is None:
        if data.generate is None:
            raise FileNotFoundError(
                f"data.root = {data.root!r}: no dataset there (no transforms*.json) and no "
                "data.generate config to create it with nesp-datagen"
            )
        if not Path(data.generate).is_file():
            raise FileNotFoundError(
                f"data.root = {data.root!r}: no dataset there, and data.generate = "
                f"{data.generate!r} is no such file"
            )
        if rank == 0:
            _generate(root, data.generate)
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            torch.distributed.barrier()
    dataset = load_dataset(root, data.format, **reader_options_of(data))
    dataset = apply_world(dataset, data.world)
    return as_training_set(dataset, data.train_split, data.channels)
