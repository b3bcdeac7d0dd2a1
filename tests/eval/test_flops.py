"""Counted FLOPs per ray against the layer-shape count of the same network."""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.data.rays import split_rays
from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.eval.flops import count_step_flops
from nesp_s2l2.train.config import ExperimentConfig
from nesp_s2l2.train.experiment import model_of


def _linear_flops(module: torch.nn.Module) -> int:
    return 2 * sum(
        m.in_features * m.out_features for m in module.modules() if isinstance(m, torch.nn.Linear)
    )


@pytest.mark.slow
def test_forward_count_equals_shape_count_and_backward_about_doubles_it():
    torch.manual_seed(0)
    ds = analytic_scene(size=6, train_azimuths=4)
    cfg = ExperimentConfig()
    cfg.model.width, cfg.model.depth, cfg.model.skip = 16, 3, 1
    cfg.model.view_width = cfg.model.background_width = 8
    cfg.sampler.num_samples, cfg.sampler.occupancy = 10, False
    for head in ("s2l2", "duff"):
        cfg.model.head = head
        model = model_of(cfg, ds.scene_bbox, 3)
        rays = split_rays(ds, "train").index(slice(0, 64))
        c = count_step_flops(model, rays)
        # Forward matmuls: the field per sample, the background per ray (exact), and for the
        # bounded heads the fused compositing's two products per composited value (samples
        # and the background) with its 0/1 selector (C, K): 2 · 2·K·C FLOPs.
        per_ray = model.field.flops_per_sample() * c["samples_per_ray"] + _linear_flops(
            model.background
        )
        if head == "s2l2":
            k = model.head.num_outputs
            per_ray += 2 * 2 * k * 3 * (c["samples_per_ray"] + 1)
        assert abs(c["forward_flops_per_ray"] - per_ray) <= 1e-9 * per_ray
        # Backward: weight and input gradients (2x forward) minus the first layers' input
        # gradients, which are not needed (inputs do not require grad).
        ratio = c["flops_per_ray"] / c["forward_flops_per_ray"]
        assert 2.5 < ratio <= 3.0
        assert all(p.grad is None for p in model.parameters())


@pytest.mark.slow
def test_count_scales_with_samples_per_ray():
    ds = analytic_scene(size=6, train_azimuths=4)
    cfg = ExperimentConfig()
    cfg.sampler.occupancy = False
    counts = []
    for n in (8, 16):
        cfg.sampler.num_samples = n
        torch.manual_seed(0)
        model = model_of(cfg, ds.scene_bbox, 3)
        counts.append(count_step_flops(model, split_rays(ds, "train").index(slice(0, 32))))
    spr = [c["samples_per_ray"] for c in counts]
    assert spr[1] > 1.8 * spr[0]
    assert (
        abs(counts[0]["flops_per_sample"] - counts[1]["flops_per_sample"])
        < 0.1 * counts[0]["flops_per_sample"]
    )
