"""The learning-rate schedule of a run: ``train.lr`` → ``train.lr_final`` along
``train.lr_schedule``, with an optional linear warm-up."""

from __future__ import annotations

import math

from nesp_s2l2.train.config import ExperimentConfig

__all__ = ["lr_at"]


def lr_at(config: ExperimentConfig, progress: float, step: int) -> float:
    """Learning rate at ``progress`` (share of the budget, 0 … 1) and optimizer ``step``:
    ``train.lr`` → ``train.lr_final`` along ``train.lr_schedule`` (exponential, or cosine),
    times a linear warm-up from 1/100 over the first ``train.lr_warmup_steps`` steps."""
    t = config.train
    p = min(max(progress, 0.0), 1.0)
    if t.lr_schedule == "cosine":
        lr = t.lr_final + (t.lr - t.lr_final) * 0.5 * (1.0 + math.cos(math.pi * p))
    else:
        lr = t.lr * (t.lr_final / t.lr) ** p
    if t.lr_warmup_steps > 0 and step < t.lr_warmup_steps:
        lr *= 0.01 + 0.99 * step / t.lr_warmup_steps
    return lr
