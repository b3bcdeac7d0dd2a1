"""Which device a run trains on: ``train.device`` (``auto``, ``cpu``, ``cuda``, ``cuda:1``)."""

from __future__ import annotations

import os

import torch

__all__ = ["resolve_device"]


def resolve_device(name: str) -> torch.device:
    """``auto`` → CUDA when available (the local rank's GPU under torchrun), else CPU.
    ValueError naming the value when CUDA is asked for and absent."""
    if name == "auto":
        if torch.cuda.is_available():
            return torch.device("cuda", int(os.environ.get("LOCAL_RANK", 0)))
        return torch.device("cpu")
    try:
        dev = torch.device(name)
    except RuntimeError:
        raise ValueError(
            f"train.device = {name!r}: not a device (auto, cpu, cuda, cuda:N)"
        ) from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"train.device = {name!r}, but CUDA is not available")
    return dev
