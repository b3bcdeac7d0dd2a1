"""Making or checking a run's dataset: load ``data.root``, generating it first with
``nesp-datagen`` (a subprocess: the library never imports Mitsuba) when it is missing and
``data.generate`` names a dataset config. A folder nesp-datagen made from another version of
that config is refused: its manifest (:data:`nesp_s2l2.io.manifest.DATASET_MANIFEST`) records
the fingerprint of the YAML and overrides it was made from (:func:`source_fingerprint`), and
the YAML's fingerprint now is compared with it — no subprocess, no Mitsuba."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import torch

from nesp_s2l2.data.config import DataConfig
from nesp_s2l2.data.training_set import load_training_dataset
from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.io.commands import console_script
from nesp_s2l2.io.manifest import DATASET_MANIFEST, mismatch, source_fingerprint

__all__ = ["prepare_dataset", "stale_dataset_reason"]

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


def _holds_other_format(root: Path, format: str) -> bool:
    """``root`` holds a dataset of another project's layout (``format``, or any when "auto")."""
    from nesp_s2l2.data import formats

    if formats.check_format(format) == formats.AUTO:
        try:
            format = formats.detect_format(root)
        except FileNotFoundError:
            return False
    return format != "nesp" and formats.detects(format, root)


def prepare_dataset(data: DataConfig, rank: int = 0) -> PolarDataset:
    """Load ``data.root`` (:func:`nesp_s2l2.data.load_training_dataset`: the training split
    from ``data.image_key``, the others from ``data.eval_image_key``); when it is missing and
    ``data.generate`` names a dataset config, create it first with ``nesp-datagen`` (a
    subprocess: this package never imports Mitsuba). A folder that nesp-datagen made from
    another version of ``data.generate`` is refused (:func:`stale_dataset_reason`)."""
    root = Path(data.root)
    has_data = root.is_dir() and (
        any(root.glob("transforms*.json")) or _holds_other_format(root, data.format)
    )
    if has_data and data.generate is not None:
        reason = stale_dataset_reason(root, data.generate)
        if reason is not None:
            raise ValueError(
                f"data.root = {str(root)!r} does not match data.generate = {data.generate!r}: "
                f"{reason}. Delete {root} to generate it again, or set data.root to another "
                "folder"
            )
    if not has_data:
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
    return load_training_dataset(
        root,
        train_split=data.train_split,
        image_key=data.image_key,
        eval_image_key=data.eval_image_key,
        raw_pattern=data.sensor,
        channels=data.channels,
        format=data.format,
        format_options=dict(data.format_options),
    )
