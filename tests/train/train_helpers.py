"""Shared by the training tests: a tiny field and a deterministic training clock."""

from __future__ import annotations

# A 1 x 8 trunk with one-frequency encodings: a few training steps take milliseconds.
TINY_MODEL = {
    "pos_frequencies": 2,
    "dir_frequencies": 1,
    "width": 8,
    "depth": 1,
    "view_width": 8,
    "background_width": 8,
    "background_depth": 1,
    "background_frequencies": 1,
}


class HalfSecondClock:
    """A ``Trainer.clock`` that advances 0.5 s per call: a training step is timed by two
    consecutive calls (its start and its end), so every step lasts exactly 0.5 s of the
    trainer's clock."""

    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        self.now += 0.5
        return self.now
