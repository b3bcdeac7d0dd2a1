"""The torch.distributed side of data-parallel training (``torchrun`` sets ``WORLD_SIZE``,
``RANK``): the process group (gloo on CPU, nccl on CUDA), the DDP wrapper, and values every
rank must agree on."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["init_process_group", "wrap_ddp", "max_over_ranks"]


def init_process_group(device: torch.device) -> None:
    """Join this process's data-parallel group (once per process)."""
    if torch.distributed.is_initialized():
        return
    if device.type == "cuda":
        torch.cuda.set_device(device)
    torch.distributed.init_process_group(backend="nccl" if device.type == "cuda" else "gloo")


def wrap_ddp(model: nn.Module, device: torch.device) -> nn.Module:
    """``model`` under DistributedDataParallel; buffers (the occupancy grid) are not synced
    each step: every rank updates them identically."""
    ids = [device.index] if device.type == "cuda" else None
    try:
        return nn.parallel.DistributedDataParallel(
            model, device_ids=ids, forward_sync_buffers=False
        )
    except TypeError:  # older torch
        return nn.parallel.DistributedDataParallel(model, device_ids=ids, broadcast_buffers=False)


def max_over_ranks(value: float, device: torch.device) -> float:
    """The largest ``value`` over all ranks (e.g. the slowest rank's step time)."""
    t = torch.tensor([value], dtype=torch.float64, device=device)
    torch.distributed.all_reduce(t, op=torch.distributed.ReduceOp.MAX)
    return float(t.item())
