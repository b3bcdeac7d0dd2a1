"""Measurements that ride along training (:class:`TrainerCallback`), and the ones a config
asks for (:func:`default_callbacks`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

from nesp_s2l2.eval.throughput import ThroughputProbe
from nesp_s2l2.train.config import ExperimentConfig
from nesp_s2l2.train.snapshots import TimeSnapshots

if TYPE_CHECKING:
    from nesp_s2l2.train.trainer import Trainer

__all__ = ["TrainerCallback", "default_callbacks"]


class TrainerCallback(Protocol):
    """An optional measurement riding along training (e.g.
    :class:`nesp_s2l2.eval.throughput.ThroughputProbe`). ``name`` keys its checkpoint state."""

    name: str

    def on_step(self, trainer: Trainer, samples: int, seconds: float) -> None:
        """After each training step: network ``samples`` evaluated, the step's ``seconds``."""

    def metrics(self) -> dict:
        """Entries merged into ``metrics.json``."""

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


def default_callbacks(config: ExperimentConfig) -> list[TrainerCallback]:
    """The measurements a config asks for: the bare-MLP throughput probe every
    ``train.bare_mlp_every`` steps (off when 0), the model snapshots at
    ``train.snapshot_seconds`` (none when empty)."""
    every = config.train.bare_mlp_every
    callbacks: list[TrainerCallback] = [ThroughputProbe(every)] if every > 0 else []
    if config.train.snapshot_seconds:
        callbacks.append(TimeSnapshots(config.train.snapshot_seconds))
    return callbacks
