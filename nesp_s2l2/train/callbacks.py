"""Measurements that ride along training (:class:`Measurement`; the ones a config asks for:
:func:`nesp_s2l2.train.trainer.default_measurements`).

A measurement returns its training callbacks (:class:`nesp_s2l2.model.TrainingCallback`, each
tagged with where it runs), as the model does; the trainer runs them with the model's. It
also adds entries to ``metrics.json`` (:meth:`Measurement.metrics`) and keeps its state in
the checkpoints, keyed by its ``name``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from nesp_s2l2.model.callbacks import TrainingCallback, TrainingCallbackLocation

if TYPE_CHECKING:
    from nesp_s2l2.train.trainer import Trainer

__all__ = ["Measurement"]


class Measurement:
    """An optional measurement riding along training (e.g.
    :class:`nesp_s2l2.train.throughput.ThroughputProbe`). By default its one callback runs
    :meth:`on_step` after each training step. ``name`` keys its checkpoint state."""

    name = "measurement"

    def get_training_callbacks(self, trainer: Trainer) -> list[TrainingCallback]:
        """The callbacks the trainer runs for this measurement."""

        def after_step(step: int) -> None:
            self.on_step(trainer, trainer.step_samples, trainer.step_seconds)

        return [TrainingCallback((TrainingCallbackLocation.AFTER_TRAIN_ITERATION,), after_step)]

    def on_step(self, trainer: Trainer, samples: int, seconds: float) -> None:
        """After each training step: network ``samples`` evaluated, the step's ``seconds``."""

    def metrics(self) -> dict:
        """Entries merged into ``metrics.json``."""
        return {}

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass
