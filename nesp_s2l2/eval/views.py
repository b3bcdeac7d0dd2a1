"""Render whole views with a trained model and score them (:mod:`nesp_s2l2.eval.metrics`)."""

from __future__ import annotations

import torch

from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.types import View
from nesp_s2l2.eval.metrics import MetricAccumulator
from nesp_s2l2.fields.heads import singular_set
from nesp_s2l2.model.pipeline import PolarRadianceModel

__all__ = ["render_view", "evaluate_views"]


@torch.no_grad()
def render_view(
    model: PolarRadianceModel, view: View, chunk: int = 16384, device: torch.device | str = "cpu"
) -> dict[str, torch.Tensor]:
    """Render one view (rays at the pixel centres, no jitter).

    Returns (CPU tensors, row 0 at the top):
        ``stokes`` ``(H, W, C, 4)`` camera-frame Stokes, ``linear`` ``(H, W, K)`` the
        composited head quantity (S2L2 values for the s2l2 head), ``opacity`` ``(H, W)``,
        ``directions`` ``(H, W, 3)`` camera ray directions, ``frames`` ``(H, W, 3, 3)``.
    """
    was_training = model.training
    model.eval()
    rays = view_rays(view)
    outs, lins, opac = [], [], []
    for i in range(0, len(rays), chunk):
        b = rays.index(slice(i, i + chunk)).to(device)
        stokes, stats = model(b.origins, b.directions, b.camera_frames, jitter=False)
        outs.append(stokes.cpu())
        lins.append(stats["linear"].cpu())
        opac.append(stats["opacity"].cpu())
    model.train(was_training)
    h, w = view.height, view.width
    return {
        "stokes": torch.cat(outs).reshape(h, w, *outs[0].shape[1:]),
        "linear": torch.cat(lins).reshape(h, w, -1),
        "opacity": torch.cat(opac).reshape(h, w),
        "directions": rays.directions.reshape(h, w, 3),
        "frames": rays.camera_frames.reshape(h, w, 3, 3),
    }


def evaluate_views(
    model: PolarRadianceModel,
    views: list[View],
    chunk: int = 16384,
    band_degrees: float = 2.0,
    device: torch.device | str = "cpu",
    on_view=None,
) -> dict:
    """Metrics over ``views`` (each must have ``stokes``; only the entries its ``mask`` marks
    observed count); ``on_view(view, rendered)`` is called after each view is rendered (e.g.
    to write images)."""
    acc = MetricAccumulator(band_degrees)
    for view in views:
        if view.stokes is None:
            raise ValueError(f"view {view.name!r} has no ground-truth image to evaluate against")
        out = render_view(model, view, chunk, device)
        target = torch.as_tensor(view.stokes, dtype=torch.float32)
        acc.add(out["stokes"], target, out["directions"], view.mask)
        if on_view is not None:
            on_view(view, out)
    return acc.result(singular_set(model.head.name))
