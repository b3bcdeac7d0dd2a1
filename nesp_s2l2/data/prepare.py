"""Making or checking a run's dataset: load ``data.root``, generating it first with
``nesp-datagen`` (a subprocess: the library never imports Mitsuba) when it is missing and
``data.generate`` names a dataset config."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import torch

from nesp_s2l2.data.config import DataConfig
from nesp_s2l2.data.loaders import load_training_dataset
from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.io.commands import console_script

__all__ = ["prepare_dataset"]


def _refuse_stale_dataset(root: Path, generate: str) -> None:
    """ValueError when the nesp-datagen folder ``root`` was made from other settings than the
    dataset config ``generate`` now gives (e.g. the YAML changed since): training on it would
    silently use the old scene."""
    cmd = [*console_script("nesp-datagen"), "--config", generate, "--out", str(root), "--check"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        reason = (done.stdout.strip() or done.stderr.strip()).splitlines()[-1:]
        raise ValueError(
            f"data.root = {str(root)!r} does not match data.generate = {generate!r}: "
            f"{reason[0] if reason else 'nesp-datagen --check failed'}. Delete {root} to "
            "generate it again, or set data.root to another folder"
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
    other settings than ``data.generate`` now gives is refused (``nesp-datagen --check``)."""
    root = Path(data.root)
    has_data = root.is_dir() and (
        any(root.glob("transforms*.json")) or _holds_other_format(root, data.format)
    )
    # .nesp_datagen.json: nesp-datagen's manifest (data_gen.dataset.MANIFEST); a folder without
    # one was not made by nesp-datagen and is never second-guessed
    if has_data and data.generate is not None and (root / ".nesp_datagen.json").is_file():
        _refuse_stale_dataset(root, data.generate)
    if not has_data:
        if data.generate is None:
            raise FileNotFoundError(
                f"data.root = {data.root!r}: no dataset there (no transforms*.json) and no "
                "data.generate config to create it with nesp-datagen"
            )
        if rank == 0:
            cmd = [*console_script("nesp-datagen"), "--config", data.generate, "--out", str(root)]
            print(f"[nesp-train] generating the dataset: {' '.join(cmd)}", flush=True)
            # Not as a shard of this data-parallel job: nesp-datagen splits its views across
            # ranks when it sees torchrun's variables, and only rank 0 runs it here.
            dist_vars = (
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
            env = {
                k: v
                for k, v in os.environ.items()
                if k not in dist_vars and not k.startswith("TORCHELASTIC_")
            }
            subprocess.run(cmd, check=True, env=env)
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
    )
