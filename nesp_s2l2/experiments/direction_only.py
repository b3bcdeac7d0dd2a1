"""Direction-only experiment under many world poses (the paper's Fig. 13, in seconds).

A small MLP of the world propagation direction z (positional encoding → ReLU MLP → a head's
raw outputs) is fitted to an analytic, continuous polarized field on the sphere: the single-
scattering Rayleigh sky (:func:`nesp_s2l2.sky.rayleigh_sky`), one channel. Pose ``p`` is the
SAME experiment rotated by a world rotation R_p: the sun, the training directions and the
observation frames are all rotated. Only two things are not rotation-invariant: the head's
world frame field (Duff: seam on the world xy-plane; θφ: poles ±ẑ) and the axis-aligned
positional encoding. The S2L2 head has no frame field, so its error over poses varies only
as much as the encoding (and any seed) makes it vary; the frame heads' errors depend on where
the sky's polarization meets their singular set.

Stokes targets and predictions are expressed in observation frames: Mitsuba camera frames
of the view direction v = −z with a random (per direction, rotated with the pose) up vector,
i.e. frames unrelated to any head's field. The loss is the MSE of the four Stokes parameters;
the (s1, s2) error |Δ(s1, s2)| does not depend on the observation frame.

Evaluation sets are fixed in the WORLD (the singular sets do not move with the scene):
``sphere`` (a Fibonacci grid), ``duff_plane`` (|elevation of z| < band°) and ``poles``
(angle to ±ẑ < band°). The metric is the RMS of the (s1, s2) components' errors,
sqrt(mean((Δs1² + Δs2²)/2)), as ``band_rmse`` of :mod:`nesp_s2l2.eval.metrics`.

All poses (or all seeds) train at once as one batched network (``torch.baddbmm``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from nesp_s2l2.fields.encodings import PositionalEncoding
from nesp_s2l2.fields.heads import build_head
from nesp_s2l2.frames import camera_frame
from nesp_s2l2.rotations import spherical_fibonacci
from nesp_s2l2.sky import rayleigh_sky

__all__ = [
    "DirectionOnlyConfig",
    "band_directions",
    "BatchedMLP",
    "DirectionField",
    "fit_direction_only",
    "EVAL_SETS",
]

EVAL_SETS = ("sphere", "duff_plane", "poles")


@dataclass
class DirectionOnlyConfig:
    """Sizes and schedule of the direction-only fit (defaults: a few seconds per head).

    Attributes:
        train_dirs: training directions (Fibonacci grid, rotated with the pose).
        eval_dirs: directions of each evaluation set.
        width, depth, frequencies: MLP hidden width and layers, encoding frequencies L.
        steps, lr, lr_final: full-batch Adam steps and the exponential lr schedule.
        sun: direction towards the sun at pose 0 (normalized).
        dop_max: maximum degree of polarization of the sky.
        band_degrees: half-width of the singular bands of the evaluation sets.
        dtype: float32 or float64.
    """

    train_dirs: int = 512
    eval_dirs: int = 1024
    width: int = 32
    depth: int = 3
    frequencies: int = 4
    steps: int = 300
    lr: float = 1e-2
    lr_final: float = 5e-4
    sun: tuple[float, float, float] = (0.3, 0.5, 0.6)
    dop_max: float = 0.8
    band_degrees: float = 2.0
    dtype: torch.dtype = torch.float32


def band_directions(
    name: str, count: int, band_degrees: float, seed: int = 0, dtype: torch.dtype = torch.float64
) -> torch.Tensor:
    """``(count, 3)`` directions uniform on the sphere within ``band_degrees`` of a singular
    set: ``"duff_plane"`` (the world xy-plane), ``"poles"`` (±ẑ, half at each), or the whole
    ``"sphere"`` (Fibonacci grid)."""
    if name == "sphere":
        return spherical_fibonacci(count, dtype)
    if not 0 < band_degrees < 90:
        raise ValueError(f"band_degrees: must be in (0, 90), got {band_degrees}")
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(count, generator=g, dtype=torch.float64)
    phi = 2 * math.pi * torch.rand(count, generator=g, dtype=torch.float64)
    s = math.sin(math.radians(band_degrees))
    if name == "duff_plane":
        z = (2 * u - 1) * s  # uniform area: z uniform
    elif name == "poles":
        c = math.cos(math.radians(band_degrees))
        z = c + (1 - c) * u
        z = torch.where(torch.arange(count) % 2 == 0, z, -z)
    else:
        raise ValueError(f"name: expected one of {', '.join(EVAL_SETS)}, got {name!r}")
    r = torch.sqrt((1 - z * z).clamp_min(0))
    return torch.stack((r * torch.cos(phi), r * torch.sin(phi), z), dim=-1).to(dtype)


class BatchedMLP(nn.Module):
    """B independent ReLU MLPs evaluated together: ``(B, N, in)`` → ``(B, N, out)``.

    Each member is initialized like ``nn.Linear`` (uniform ±1/sqrt(fan_in)) from its own
    seed in ``seeds`` (equal seeds give identical members).
    """

    def __init__(self, in_dim: int, width: int, depth: int, out_dim: int, seeds: list[int]):
        super().__init__()
        if depth < 1 or width < 1:
            raise ValueError(f"width, depth: must be positive, got {width}, {depth}")
        dims = [in_dim] + [width] * depth + [out_dim]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for a, b in zip(dims[:-1], dims[1:], strict=True):
            ws, bs = [], []
            for s in seeds:
                g = torch.Generator().manual_seed(int(s) * 7919 + a * 31 + b)
                bound = 1.0 / math.sqrt(a)
                ws.append((torch.rand(a, b, generator=g) * 2 - 1) * bound)
                bs.append((torch.rand(1, b, generator=g) * 2 - 1) * bound)
            self.weights.append(nn.Parameter(torch.stack(ws)))
            self.biases.append(nn.Parameter(torch.stack(bs)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n = len(self.weights)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(b, x, w)
            if i < n - 1:
                x = torch.relu(x)
        return x


class DirectionField(nn.Module):
    """Positional encoding of z → :class:`BatchedMLP` → head → observation-frame Stokes."""

    def __init__(self, head: str, width: int, depth: int, frequencies: int, seeds: list[int]):
        super().__init__()
        self.head = build_head(head, channels=1)
        self.encoding = PositionalEncoding(3, frequencies)
        self.mlp = BatchedMLP(self.encoding.out_dim, width, depth, self.head.num_outputs, seeds)

    def forward(self, z: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
        """``z`` ``(B, N, 3)`` propagation directions, ``frames`` ``(B, N, 3, 3)`` →
        Stokes ``(B, N, 4)`` in ``frames``."""
        raw = self.mlp(self.encoding(z))
        return self.head(raw, z, frames)[..., 0, :]


def _observation(
    z: torch.Tensor, up: torch.Tensor, sun: torch.Tensor, dop_max: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """(frames ``(..., 3, 3)``, sky Stokes ``(..., 4)``) for propagation directions z."""
    frames = camera_frame(-z, up, validate=False)
    return frames, rayleigh_sky(-z, frames, sun, dop_max, validate=False)


def _random_up(n: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.nn.functional.normalize(
        torch.randn(n, 3, generator=g, dtype=torch.float64), dim=-1
    )


def fit_direction_only(
    head: str,
    rotations: torch.Tensor,
    seeds: list[int] | None = None,
    config: DirectionOnlyConfig | None = None,
) -> dict:
    """Fit one direction-only network per world pose (or per seed) with ``head``.

    Args:
        head: head name (``s2l2``, ``duff``, ``duff_linear``, ``theta_phi``).
        rotations: ``(B, 3, 3)`` world poses, one network each.
        seeds: ``B`` initialization seeds (default: all 0, i.e. identical initial networks,
            so that poses differ only by the pose).
        config: sizes and schedule.

    Returns:
        dict of float64 tensors ``(B,)``: ``<set>_rmse`` for set in :data:`EVAL_SETS` (RMS of
        the s1, s2 errors), ``s0_rmse`` (sphere), ``final_loss``; plus ``losses`` ``(steps,)``
        of the batch-mean loss.
    """
    cfg = config or DirectionOnlyConfig()
    rot = torch.as_tensor(rotations, dtype=torch.float64)
    if rot.dim() != 3 or rot.shape[-2:] != (3, 3):
        raise ValueError(f"rotations: expected (B, 3, 3), got {tuple(rot.shape)}")
    b = rot.shape[0]
    seeds = [0] * b if seeds is None else list(seeds)
    if len(seeds) != b:
        raise ValueError(f"seeds: expected {b} seeds (one per pose), got {len(seeds)}")
    dt = cfg.dtype
    sun0 = torch.nn.functional.normalize(torch.tensor(cfg.sun, dtype=torch.float64), dim=0)
    # Training set: pose-0 directions/ups rotated by each pose.
    z0 = spherical_fibonacci(cfg.train_dirs)
    up0 = _random_up(cfg.train_dirs, 1)
    z = torch.einsum("bij,nj->bni", rot, z0)
    up = torch.einsum("bij,nj->bni", rot, up0)
    sun = torch.einsum("bij,j->bi", rot, sun0)[:, None, :]
    frames, target = _observation(z, up, sun, cfg.dop_max)
    z, frames, target = z.to(dt), frames.to(dt), target.to(dt)

    torch.manual_seed(0)
    model = DirectionField(head, cfg.width, cfg.depth, cfg.frequencies, seeds).to(dt)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    losses = []
    for step in range(cfg.steps):
        lr = cfg.lr * (cfg.lr_final / cfg.lr) ** (step / max(cfg.steps - 1, 1))
        for group in opt.param_groups:
            group["lr"] = lr
        pred = model(z, frames)
        per_member = ((pred - target) ** 2).mean(dim=(1, 2))
        loss = per_member.sum()  # members are independent: each gets its own MSE gradient
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(float(per_member.detach().mean()))

    out: dict = {"final_loss": per_member.detach().double(), "losses": torch.tensor(losses)}
    with torch.no_grad():
        for name in EVAL_SETS:
            ze = band_directions(name, cfg.eval_dirs, cfg.band_degrees, seed=3)
            upe = _random_up(cfg.eval_dirs, 2)
            zb = ze.expand(b, -1, -1)
            fe, te = _observation(zb, upe.expand(b, -1, -1), sun, cfg.dop_max)
            pe = model(zb.to(dt), fe.to(dt)).double()
            err = pe - te
            out[f"{name}_rmse"] = torch.sqrt((err[..., 1:3] ** 2).mean(dim=(1, 2)))
            if name == "sphere":
                out["s0_rmse"] = torch.sqrt((err[..., 0] ** 2).mean(dim=1))
    return out
