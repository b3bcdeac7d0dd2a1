"""Model snapshots at given training times or steps, for quality-against-time and
quality-against-steps curves.

:class:`TimeSnapshots` rides along training (a :class:`~nesp_s2l2.train.callbacks.Measurement`)
and saves the model's weights the first time the training clock (``Trainer.elapsed``: step
time, checkpoints and evaluations excluded) passes each of ``train.snapshot_seconds``, to
``<run_dir>/snapshots/t<seconds>.pt`` (atomically). Each file holds ``model`` (the state dict),
``step`` and ``elapsed`` (the clock when it was taken). Saving a demo model takes about a
millisecond and happens outside the step timing, so the curve is the run's own.
:func:`snapshot_paths` lists them in time order
(:mod:`nesp_s2l2.experiments.time_to_quality` scores them).

:class:`StepSnapshots` does the same at the optimizer steps of ``train.snapshot_steps``, to
``<run_dir>/snapshots/s<step>.pt`` (:func:`step_snapshot_paths` lists them): machine-independent,
for runs with a step budget (:mod:`nesp_s2l2.experiments.seam_steps` scores them).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from nesp_s2l2.io.atomic import atomic_path
from nesp_s2l2.train.callbacks import Measurement

if TYPE_CHECKING:
    from nesp_s2l2.train.trainer import Trainer

__all__ = [
    "TimeSnapshots",
    "StepSnapshots",
    "snapshot_dir",
    "snapshot_paths",
    "step_snapshot_paths",
]


def snapshot_dir(run_dir: str | os.PathLike) -> Path:
    """``<run_dir>/snapshots``."""
    return Path(run_dir) / "snapshots"


def snapshot_paths(run_dir: str | os.PathLike) -> list[Path]:
    """The run's snapshot files, earliest first (empty when there are none)."""
    folder = snapshot_dir(run_dir)
    if not folder.is_dir():
        return []
    return sorted(folder.glob("t*.pt"), key=lambda p: float(p.stem[1:]))


def step_snapshot_paths(run_dir: str | os.PathLike) -> list[Path]:
    """The run's step snapshot files, earliest step first (empty when there are none)."""
    folder = snapshot_dir(run_dir)
    if not folder.is_dir():
        return []
    return sorted(folder.glob("s*.pt"), key=lambda p: int(p.stem[1:]))


def _save_snapshot(trainer: Trainer, filename: str, **extra: float) -> None:
    state = {
        "model": trainer.model.state_dict(),
        "step": trainer.step,
        "elapsed": trainer.elapsed,
        **extra,
    }
    with atomic_path(snapshot_dir(trainer.run_dir) / filename) as tmp:
        torch.save(state, tmp)


class TimeSnapshots(Measurement):
    """Save the model when the training clock first reaches each of ``seconds``.

    Args:
        seconds: training times (s), ascending and positive (the config checks them).
    """

    name = "time_snapshots"

    def __init__(self, seconds: list[float]) -> None:
        self.seconds = sorted(float(s) for s in seconds)
        self.taken = 0  # how many of ``seconds`` have been saved

    def on_step(self, trainer: Trainer, samples: int, seconds: float) -> None:
        while self.taken < len(self.seconds) and trainer.elapsed >= self.seconds[self.taken]:
            if trainer.is_main:
                self._save(trainer, self.seconds[self.taken])
            self.taken += 1

    def _save(self, trainer: Trainer, target: float) -> None:
        _save_snapshot(trainer, f"t{target:g}.pt", target_seconds=target)

    def metrics(self) -> dict:
        return {"snapshots": self.taken}

    def state_dict(self) -> dict:
        return {"taken": self.taken}

    def load_state_dict(self, state: dict) -> None:
        self.taken = int(state["taken"])


class StepSnapshots(Measurement):
    """Save the model after each optimizer step of ``steps`` (ascending, positive).

    Args:
        steps: optimizer steps (the step count after the step), ascending and positive.
    """

    name = "step_snapshots"

    def __init__(self, steps: list[int]) -> None:
        self.steps = sorted(int(s) for s in steps)
        self.taken = 0  # how many of ``steps`` have been saved

    def on_step(self, trainer: Trainer, samples: int, seconds: float) -> None:
        while self.taken < len(self.steps) and trainer.step >= self.steps[self.taken]:
            if trainer.is_main:
                _save_snapshot(trainer, f"s{self.steps[self.taken]}.pt")
            self.taken += 1

    def metrics(self) -> dict:
        return {"step_snapshots": self.taken}

    def state_dict(self) -> dict:
        return {"taken": self.taken}

    def load_state_dict(self, state: dict) -> None:
        self.taken = int(state["taken"])
