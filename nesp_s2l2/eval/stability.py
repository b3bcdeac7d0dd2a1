"""Numerical stability of the heads where frame fields fail, and float32 against float64.

Three checks, each a function returning plain numbers:

- :func:`gradient_check` — one MSE loss step through ``head(raw, z, camera_frames)`` at
  directions exactly ON a singular set (±ẑ: the θφ poles; the world xy-plane z_z = 0: the
  Duff seam), polarized and unpolarized (raw outputs at the head's zero-polarization point,
  unpolarized targets). Counts NaN/inf entries of the gradients with respect to the raw
  network outputs and to the propagation directions (camera frames are built from the
  directions, as when camera poses are refined), and reports the largest finite magnitude.
  Also the same near the set (ε = 1e-2 … 1e-6 rad), where a frame field's derivative grows.
- :func:`continuity_check` — the camera-frame Stokes of the SAME raw outputs on the two
  sides of a singular set, ε away: a continuous head's difference vanishes as ε → 0; a frame
  head's stays O(|polarization|) (the seam), whatever ε.
- :func:`field_scores` and :func:`parameter_agreement` — held-out metrics of a field at a
  given float precision, and the relative difference of two fields' parameters: the
  measurements of the float32-against-float64 training check
  (:func:`nesp_s2l2.experiments.precision.precision_agreement`, which trains).

A textbook θφ frame (``"theta_phi_textbook"``: θ = acos(z_z), φ = atan2(z_y, z_x), then
e_θ, e_φ from the angles, as many renderers write it) is included as a reference for where
NaN gradients come from; the project's frame fields are written with safe divisions.
"""

from __future__ import annotations

import math

import torch

from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.eval.metrics import MetricAccumulator
from nesp_s2l2.fields.heads import HEAD_NAMES, build_head
from nesp_s2l2.frames import camera_frame, rotate_stokes

__all__ = [
    "SINGULAR_CASES",
    "singular_directions",
    "near_singular_directions",
    "zero_polarization_raw",
    "gradient_check",
    "continuity_check",
    "field_scores",
    "parameter_agreement",
    "textbook_theta_phi_frame",
    "STABILITY_HEADS",
]

SINGULAR_CASES = ("+z", "-z", "xy_plane")
STABILITY_HEADS = (*HEAD_NAMES, "theta_phi_textbook")
# Camera "up" for the observation frames: parallel to none of the test directions.
_UP = (0.3, -0.5, 0.81)


def singular_directions(case: str, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """``(N, 3)`` propagation directions exactly on a singular set: ``"+z"``, ``"-z"`` (one
    each) or ``"xy_plane"`` (z_z = 0 at azimuths 0°, 30°, 45°, 90°, 127°, 200°)."""
    if case == "+z":
        return torch.tensor([[0.0, 0.0, 1.0]], dtype=dtype)
    if case == "-z":
        return torch.tensor([[0.0, 0.0, -1.0]], dtype=dtype)
    if case == "xy_plane":
        az = torch.tensor([0.0, 30.0, 45.0, 90.0, 127.0, 200.0], dtype=torch.float64)
        az = torch.deg2rad(az)
        z = torch.stack((torch.cos(az), torch.sin(az), torch.zeros_like(az)), -1)
        z[3] = torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64)  # exact
        return z.to(dtype)
    raise ValueError(f"case: expected one of {', '.join(SINGULAR_CASES)}, got {case!r}")


def near_singular_directions(
    case: str, eps: float, dtype: torch.dtype = torch.float64
) -> tuple[torch.Tensor, torch.Tensor]:
    """Two ``(N, 3)`` direction sets ``eps`` radians off a singular set on either "side":

    - ``"xy_plane"``: elevation +eps and −eps at azimuths 30°, 60°, 135° (the Duff frame
      turns (s1, s2) by −4ψ across the plane: a sign flip at 45°-like azimuths);
    - ``"+z"`` / ``"-z"``: colatitude eps from the pole at azimuths φ and φ + 90° (the θφ
      frame there differs by a quarter turn, which flips the sign of (s1, s2)).
    """
    if eps <= 0:
        raise ValueError(f"eps: must be > 0, got {eps}")
    az = torch.deg2rad(torch.tensor([30.0, 60.0, 135.0], dtype=torch.float64))
    if case == "xy_plane":
        c, s = math.cos(eps), math.sin(eps)
        a = torch.stack((c * torch.cos(az), c * torch.sin(az), torch.full_like(az, s)), -1)
        b = a * torch.tensor([1.0, 1.0, -1.0], dtype=torch.float64)
    elif case in ("+z", "-z"):
        sign = 1.0 if case == "+z" else -1.0
        s, c = math.sin(eps), math.cos(eps)

        def ring(phi: torch.Tensor) -> torch.Tensor:
            return torch.stack(
                (s * torch.cos(phi), s * torch.sin(phi), torch.full_like(phi, sign * c)), -1
            )

        a, b = ring(az), ring(az + 0.5 * math.pi)
    else:
        raise ValueError(f"case: expected one of {', '.join(SINGULAR_CASES)}, got {case!r}")
    return a.to(dtype), b.to(dtype)


def textbook_theta_phi_frame(z: torch.Tensor) -> torch.Tensor:
    """θφ frame from the angles θ = acos(z_z), φ = atan2(z_y, z_x) (no safe guards)."""
    theta = torch.acos(z[..., 2].clamp(-1.0, 1.0))
    phi = torch.atan2(z[..., 1], z[..., 0])
    ct, st, cp, sp = torch.cos(theta), torch.sin(theta), torch.cos(phi), torch.sin(phi)
    x = torch.stack((ct * cp, ct * sp, -st), -1)
    y = torch.stack((-sp, cp, torch.zeros_like(cp)), -1)
    w = torch.stack((st * cp, st * sp, ct), -1)
    return torch.stack((x, y, w), dim=-1)


class _TextbookThetaPhiHead(torch.nn.Module):
    """The θφ angle head with :func:`textbook_theta_phi_frame` (reference only)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.inner = build_head("theta_phi", channels)
        self.num_outputs = self.inner.num_outputs
        self.channels = channels
        self.name = "theta_phi_textbook"

    def forward(self, raw, directions, camera_frames):
        s = self.inner.stokes(raw)
        world = textbook_theta_phi_frame(directions).unsqueeze(-3)
        return rotate_stokes(s, world, camera_frames.unsqueeze(-3), validate=False)


def _head(name: str, channels: int):
    if name == "theta_phi_textbook":
        return _TextbookThetaPhiHead(channels)
    return build_head(name, channels)


def zero_polarization_raw(name: str, n: int, channels: int, dtype=torch.float64) -> torch.Tensor:
    """Raw outputs ``(n, num_outputs)`` at which the head emits unpolarized light (s0 ≈ 0.7):
    polarized part exactly 0 for ``s2l2``/``duff_linear``; DoP = sigmoid(−200) for the angle
    heads (0 in float32, 1e-87 in float64)."""
    head = _head(name, channels)
    per = head.num_outputs // channels
    raw = torch.zeros(n, channels, per, dtype=dtype)
    if name in ("duff", "theta_phi", "theta_phi_textbook"):
        raw[..., 1] = -200.0
        raw[..., 3] = 0.3
    return raw.flatten(-2)


def _observation_frames(z: torch.Tensor) -> torch.Tensor:
    up = torch.tensor(_UP, dtype=z.dtype).expand_as(z)
    return camera_frame(-z, up, validate=False)


def gradient_check(
    name: str,
    directions: torch.Tensor,
    polarized: bool = True,
    channels: int = 3,
    seed: int = 0,
) -> dict:
    """One loss gradient at ``directions`` ``(N, 3)`` (dtype of the directions).

    Loss: MSE between the head's camera-frame Stokes and a target (a random valid polarized
    one, or unpolarized with the raw outputs at the zero-polarization point).

    Returns:
        ``nonfinite_raw``, ``nonfinite_dir``: NaN/inf counts of the gradients w.r.t. raw
        outputs and directions; ``max_grad_raw``, ``max_grad_dir``: largest finite
        magnitudes; ``nonfinite_output``: NaN/inf in the Stokes output; ``entries_raw``,
        ``entries_dir``: gradient sizes.
    """
    dtype = directions.dtype
    g = torch.Generator().manual_seed(seed)
    head = _head(name, channels).to(dtype)
    n = directions.shape[0]
    if polarized:
        raw = torch.randn(n, head.num_outputs, generator=g, dtype=torch.float64).to(dtype)
        s0 = 0.5 + torch.rand(n, channels, 1, generator=g, dtype=torch.float64)
        pol = torch.randn(n, channels, 3, generator=g, dtype=torch.float64)
        pol = pol / pol.norm(dim=-1, keepdim=True) * 0.6 * s0
        target = torch.cat((s0, pol), -1).to(dtype)
    else:
        raw = zero_polarization_raw(name, n, channels, dtype)
        target = torch.zeros(n, channels, 4, dtype=dtype)
        target[..., 0] = 0.5
    raw = raw.clone().requires_grad_(True)
    z = directions.clone().requires_grad_(True)
    frames = _observation_frames(z)
    stokes = head(raw, z, frames)
    loss = ((stokes - target) ** 2).mean()
    grad_raw, grad_dir = torch.autograd.grad(loss, (raw, z), allow_unused=True)
    grad_dir = torch.zeros_like(z) if grad_dir is None else grad_dir

    def stats(t: torch.Tensor) -> tuple[int, float]:
        bad = int((~torch.isfinite(t)).sum())
        fin = t[torch.isfinite(t)]
        return bad, float(fin.abs().max()) if fin.numel() else math.nan

    bad_raw, max_raw = stats(grad_raw)
    bad_dir, max_dir = stats(grad_dir)
    return {
        "nonfinite_raw": bad_raw,
        "nonfinite_dir": bad_dir,
        "max_grad_raw": max_raw,
        "max_grad_dir": max_dir,
        "nonfinite_output": int((~torch.isfinite(stokes)).sum()),
        "entries_raw": grad_raw.numel(),
        "entries_dir": grad_dir.numel(),
    }


def continuity_check(
    name: str,
    case: str,
    eps: float,
    channels: int = 1,
    seed: int = 0,
    dtype: torch.dtype = torch.float64,
) -> float:
    """Largest |Δ(s1, s2)| ÷ s0 between the camera-frame outputs of the same raw outputs at
    the two direction sets of :func:`near_singular_directions` (observation frames from a
    common up vector, so they differ by O(eps) themselves)."""
    a, b = near_singular_directions(case, eps, dtype)
    head = _head(name, channels).to(dtype)
    g = torch.Generator().manual_seed(seed)
    raw = torch.randn(a.shape[0], head.num_outputs, generator=g, dtype=torch.float64).to(dtype)
    with torch.no_grad():
        sa = head(raw, a, _observation_frames(a))
        sb = head(raw, b, _observation_frames(b))
    return float(((sa[..., 1:3] - sb[..., 1:3]).norm(dim=-1) / sa[..., 0]).max())


def field_scores(model: torch.nn.Module, views: list, dtype: torch.dtype) -> dict:
    """Held-out metrics (:class:`~nesp_s2l2.eval.metrics.MetricAccumulator`) of a radiance
    field rendered whole-view at ``dtype`` (no jitter, no chunking) on ``views``."""
    acc = MetricAccumulator()
    with torch.no_grad():
        for view in views:
            r = view_rays(view, dtype)
            pred, _ = model(r.origins, r.directions, r.camera_frames)
            hw = (view.height, view.width)
            acc.add(
                pred.reshape(*hw, -1, 4),
                r.stokes.reshape(*hw, -1, 4),
                r.directions.reshape(*hw, 3),
            )
    return acc.result()


def parameter_agreement(a: torch.nn.Module, b: torch.nn.Module) -> dict:
    """``param_rel_diff`` (‖θa − θb‖ / ‖θb‖, in float64) and ``nonfinite`` (NaN/inf
    parameters of both) of two models of the same architecture."""
    pa = torch.cat([p.detach().double().flatten() for p in a.parameters()])
    pb = torch.cat([p.detach().double().flatten() for p in b.parameters()])
    return {
        "param_rel_diff": float((pa - pb).norm() / pb.norm()),
        "nonfinite": int((~torch.isfinite(pa)).sum() + (~torch.isfinite(pb)).sum()),
    }
