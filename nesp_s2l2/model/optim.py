"""The optimizer of the radiance-field models (the pipeline and the bare-MLP probe share it, so
their throughput ratio compares like with like)."""

from __future__ import annotations

from collections.abc import Iterable

import torch

__all__ = ["adam"]


def adam(
    params: Iterable[torch.nn.Parameter] | Iterable[dict], lr: float, eps: float = 1e-15
) -> torch.optim.Adam:
    """Adam with one fused kernel over all parameters (``fused=True``: about 4× faster steps
    than the per-tensor loop on a 1-thread CPU for the 4×64 field), falling back to the
    default implementation where torch has no fused Adam for the parameters' device/dtype.
    ``params``: parameters, or parameter groups (dicts, as ``torch.optim`` takes them)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, eps=eps, fused=True)
    except (RuntimeError, ValueError):
        return torch.optim.Adam(params, lr=lr, eps=eps)
