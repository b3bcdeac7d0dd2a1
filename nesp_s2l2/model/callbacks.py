"""Training callbacks, as nerfstudio's ``TrainingCallback``: a function tagged with where in
the training loop it runs (:class:`TrainingCallbackLocation`). The model returns its own
(:meth:`PolarRadianceModel.get_training_callbacks`: the occupancy grid's schedule before each
step, full sampling after training), the trainer's measurements theirs
(:mod:`nesp_s2l2.train.callbacks`), and :class:`nesp_s2l2.train.trainer.Trainer` runs them all,
in order, at each location."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

__all__ = ["TrainingCallback", "TrainingCallbackLocation"]


class TrainingCallbackLocation(Enum):
    """Where in the training loop a callback runs."""

    BEFORE_TRAIN_ITERATION = "before_train_iteration"  # before step ``step`` (0-based), timed
    AFTER_TRAIN_ITERATION = "after_train_iteration"  # after a step: ``step`` steps done
    AFTER_TRAIN = "after_train"  # the budget is spent, before the last checkpoint


@dataclass(frozen=True)
class TrainingCallback:
    """``func(step)`` at each location of ``where_to_run``; ``step`` is the trainer's step
    counter there (the step about to run before an iteration, the steps done after one)."""

    where_to_run: tuple[TrainingCallbackLocation, ...]
    func: Callable[[int], None]

    def run_callback_at_location(self, step: int, location: TrainingCallbackLocation) -> None:
        """Run when ``location`` is one of ours."""
        if location in self.where_to_run:
            self.func(step)
