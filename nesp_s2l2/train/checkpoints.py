"""Checkpoints of a run folder: ``checkpoints/last.pt`` and the one before it,
``checkpoints/previous.pt``.

Each save writes the new checkpoint to a temporary name, moves ``last.pt`` to
``previous.pt`` and the new file to ``last.pt`` (both renames atomic), so at every moment at
least one complete checkpoint is on disk. :func:`load_run_checkpoint` reads ``last.pt`` and,
when it is damaged (truncated, corrupt), falls back to ``previous.pt`` with a warning.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import torch

from nesp_s2l2.io.atomic import atomic_path

__all__ = [
    "CheckpointError",
    "checkpoint_path",
    "previous_checkpoint_path",
    "save_checkpoint",
    "load_checkpoint",
    "load_run_checkpoint",
]


class CheckpointError(ValueError):
    """A checkpoint file that cannot be read (truncated or corrupt); the message names it."""


def checkpoint_path(run_dir: str | os.PathLike) -> Path:
    """``<run_dir>/checkpoints/last.pt``."""
    return Path(run_dir) / "checkpoints" / "last.pt"


def previous_checkpoint_path(run_dir: str | os.PathLike) -> Path:
    """``<run_dir>/checkpoints/previous.pt``: the checkpoint saved before ``last.pt``."""
    return Path(run_dir) / "checkpoints" / "previous.pt"


def save_checkpoint(
    path: str | os.PathLike, state: dict[str, Any], keep_previous: bool = True
) -> None:
    """``torch.save`` atomically (:func:`nesp_s2l2.io.atomic.atomic_path`); with
    ``keep_previous`` the checkpoint that was at ``path`` becomes ``previous.pt`` beside it
    (pass False when that file is known to be damaged, so the good previous one stays)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
        if keep_previous and path.is_file():
            os.replace(path, path.with_name("previous.pt"))


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> dict:
    """The state saved at ``path``. FileNotFoundError when there is none; CheckpointError (one
    line naming the file) when it cannot be read."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    try:
        state = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as exc:  # truncated zip, bad pickle, wrong format: torch raises many kinds
        text = " ".join(str(exc).split())
        reason = text.split(". ")[0].rstrip(".")[:120] or type(exc).__name__
        raise CheckpointError(
            f"checkpoint {path} is damaged (truncated or corrupt: {reason})"
        ) from None
    if not isinstance(state, dict) or "model" not in state:
        raise CheckpointError(f"checkpoint {path} is not a nesp-train checkpoint")
    return state


def load_run_checkpoint(
    run_dir: str | os.PathLike, map_location: str | torch.device = "cpu"
) -> tuple[dict, Path]:
    """(state, file it came from) of a run folder's latest readable checkpoint: ``last.pt``,
    or ``previous.pt`` with a warning on stderr when ``last.pt`` is missing or damaged.
    Errors (one line, naming the files): FileNotFoundError when neither exists,
    CheckpointError when none is readable."""
    last, previous = checkpoint_path(run_dir), previous_checkpoint_path(run_dir)
    try:
        return load_checkpoint(last, map_location), last
    except (CheckpointError, FileNotFoundError) as exc:
        if not previous.is_file():
            raise
        try:
            state = load_checkpoint(previous, map_location)
        except CheckpointError as exc_previous:
            raise CheckpointError(f"{exc}; and {exc_previous}") from None
        print(
            f"warning: {exc}; using the one before it, {previous} (step {state.get('step')})",
            file=sys.stderr,
            flush=True,
        )
        return state, previous
