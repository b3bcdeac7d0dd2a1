"""float32 against float64 training: the same small radiance field trained at both precisions
from identical weights on identical batches (analytic scene, no jitter, no occupancy grid),
then measured with :func:`nesp_s2l2.eval.stability.field_scores` and
:func:`~nesp_s2l2.eval.stability.parameter_agreement` (``scripts/stability.py``, section 4).

The loop is a bare Adam loop on a fixed batch order, not :class:`~nesp_s2l2.train.trainer.Trainer`:
the check needs both precisions to see exactly the same batches and updates (no learning-rate
schedule, occupancy grid or jitter), and the Trainer has no float64 mode.
"""

from __future__ import annotations

import torch

from nesp_s2l2.data.rays import split_rays
from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.eval.stability import field_scores, parameter_agreement
from nesp_s2l2.model import ModelConfig, SamplerConfig, build_model

__all__ = ["train_on_fixed_batches", "precision_agreement"]


def train_on_fixed_batches(
    model: torch.nn.Module, rays, steps: int, batch: int, lr: float, seed: int
) -> list[float]:
    """``steps`` Adam steps (``lr``, eps 1e-15) of the Stokes MSE on ``batch`` rays drawn from
    ``rays`` in an order fixed by ``seed`` (the same for any dtype), no jitter; returns the
    losses."""
    g = torch.Generator().manual_seed(seed)
    order = [torch.randint(len(rays), (batch,), generator=g) for _ in range(steps)]
    opt = torch.optim.Adam(model.parameters(), lr=lr, eps=1e-15)
    losses = []
    for idx in order:
        b = rays.index(idx)
        pred, _ = model(b.origins, b.directions, b.camera_frames, jitter=False)
        loss = ((pred - b.stokes) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    return losses


def precision_agreement(
    head: str = "s2l2", steps: int = 40, size: int = 10, batch: int = 256, seed: int = 0
) -> dict:
    """Train the same small field in float32 and float64 (see the module docstring).

    Returns ``s0_psnr_32``, ``s0_psnr_64``, ``psnr_diff_db``, ``stokes_rmse_rel_diff`` (held-
    out Stokes RMSE, relative), ``param_rel_diff`` (‖θ32 − θ64‖ / ‖θ64‖), ``final_loss_32``,
    ``final_loss_64`` and the ``nonfinite`` count of parameters after training.
    """
    ds = analytic_scene(size=size, train_azimuths=8)
    model_cfg = ModelConfig(
        head=head, width=32, depth=2, skip=None, view_width=32, background_width=32
    )
    sampler_cfg = SamplerConfig(num_samples=24, occupancy=False, box_padding=0.05)
    torch.manual_seed(seed)
    m32 = build_model(model_cfg, sampler_cfg, ds.scene_bbox, 3)
    m64 = build_model(model_cfg, sampler_cfg, ds.scene_bbox, 3)
    m64.load_state_dict(m32.state_dict())
    m64 = m64.double()
    rays = split_rays(ds, "train")
    out: dict = {"head": head, "steps": steps}
    for tag, model, dt in (("32", m32, torch.float32), ("64", m64, torch.float64)):
        losses = train_on_fixed_batches(model, rays.to("cpu", dt), steps, batch, 5e-3, seed)
        res = field_scores(model, ds.splits["test"], dt)
        out[f"s0_psnr_{tag}"] = res["s0_psnr"]
        out[f"stokes_rmse_{tag}"] = 10 ** (-res["stokes_psnr"] / 20)
        out[f"final_loss_{tag}"] = losses[-1]
    params = parameter_agreement(m32, m64)
    out["param_rel_diff"] = params["param_rel_diff"]
    out["psnr_diff_db"] = abs(out["s0_psnr_32"] - out["s0_psnr_64"])
    out["stokes_rmse_rel_diff"] = (
        abs(out["stokes_rmse_32"] - out["stokes_rmse_64"]) / out["stokes_rmse_64"]
    )
    out["nonfinite"] = params["nonfinite"]
    return out
