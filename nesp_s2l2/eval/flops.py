"""Counted floating-point operations per ray of one training step of a radiance model.

The count is measured, not derived from layer shapes: one forward pass of a batch of rays
through :class:`nesp_s2l2.model.pipeline.PolarRadianceModel` (sampler → field → compositing →
head → camera Stokes), the MSE loss against the rays' targets and its backward pass run
under :class:`torch.utils.flop_counter.FlopCounterMode`; the total is divided by the number of
rays. FlopCounterMode counts the matrix products (``mm``, ``addmm``, ``bmm``, convolutions,
attention) at 2 FLOPs per multiply-add, and ignores element-wise work (activations,
encodings, the S2L2 or frame-rotation arithmetic), which is a few per cent of an MLP's cost.
The fused compositing of the bounded heads (``s2l2``, ``duff_linear``) does its per-channel
sums as products with a small 0/1 matrix, and those count: 4·K·C FLOPs forward per composited
value (K head outputs, C channels), about 1 % of the 2×64 field's.

The number depends on the model's occupancy grid (empty cells are skipped), so count on the
trained model to get what a training step costs at the end of training.
"""

from __future__ import annotations

import torch
from torch.utils.flop_counter import FlopCounterMode

from nesp_s2l2.data.types import RayBundle

__all__ = ["count_step_flops"]


def count_step_flops(model: torch.nn.Module, rays: RayBundle, backward: bool = True) -> dict:
    """FLOPs of one training step on ``rays`` (forward + loss + backward), per ray and sample.

    Args:
        model: a ``PolarRadianceModel`` (``model(origins, directions, camera_frames)`` →
            ``(stokes (N, C, 4), stats)`` with ``stats["samples"]`` network evaluations).
        rays: ``RayBundle`` of N rays with ``stokes`` targets ``(N, C, 4)``.
        backward: include the backward pass (training step) or not (rendering).

    Returns:
        dict with ``flops_per_ray``, ``forward_flops_per_ray``, ``samples_per_ray``,
        ``flops_per_sample`` (total ÷ samples), ``rays`` and ``total_flops``. The model's
        parameter gradients are left cleared.
    """
    if rays.stokes is None:
        raise ValueError("rays: a RayBundle with stokes targets is needed to count a step")
    n = len(rays)
    if n < 1:
        raise ValueError("rays: the bundle is empty")
    device = next(model.parameters()).device
    rays = rays.to(device)
    was_training = model.training
    model.train()
    model.zero_grad(set_to_none=True)
    counter = FlopCounterMode(display=False)
    with counter:
        pred, stats = model(rays.origins, rays.directions, rays.camera_frames, jitter=False)
        loss = ((pred - rays.stokes) ** 2).mean()
        forward = counter.get_total_flops()
        if backward:
            loss.backward()
    total = counter.get_total_flops()
    model.zero_grad(set_to_none=True)
    model.train(was_training)
    samples = int(stats["samples"])
    return {
        "flops_per_ray": total / n,
        "forward_flops_per_ray": forward / n,
        "samples_per_ray": samples / n,
        "flops_per_sample": total / max(samples, 1),
        "rays": n,
        "total_flops": int(total),
    }
