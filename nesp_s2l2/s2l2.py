"""The S2L2 representation: 12 frame-free reals per Stokes vector (Yi et al., TOG 2025).

This file is THE place where the coefficient convention lives (docs/conventions.md,
the PSH/``spherical`` convention). For a Stokes vector s in frame F (columns x, y, z; z the
propagation direction), with c = s1 + i s2:

    r0 = s0,  r11 = s3,
    r_{2m+5} + i r_{2m+6} = sqrt(4π/5) · c · conj(₂Y₂ₘ(F)),   m = −2..2  (r1 .. r10)

so the layout of the last axis is
``[s0, Re m=−2, Im m=−2, Re m=−1, Im m=−1, Re m=0, Im m=0, Re m=1, Im m=1, Re m=2, Im m=2, s3]``.

₂Y₂ₘ(F) is evaluated pole-free from the frame vectors alone (no spherical angles): with
m = (x + i y)/√2, a = m_x − i m_y, b = m_x + i m_y and K = sqrt(5/4π),

    ₂Y₂,₋₂ = K a²/2,  ₂Y₂,₋₁ = K a m_z,  ₂Y₂,₀ = K sqrt(3/2) m_z²,
    ₂Y₂,₁ = −K b m_z,  ₂Y₂,₂ = K b²/2.

S2L2Inv(r; F) = (r0, Re σ, Im σ, r11) with σ = sqrt(4π/5) Σ_m (r_{2m+5} + i r_{2m+6}) ₂Y₂ₘ(F),
the adjoint of S2L2 at F and its left inverse (Σ_m |₂Y₂ₘ|² = 5/4π).

Everything is real arithmetic on ``(..., k)`` tensors: vectorized, float32/float64, CPU/CUDA,
autograd, numpy in → numpy out.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from nesp_s2l2._checks import (
    array_function,
    broadcast_batch,
    check_finite,
    check_frame,
    check_trailing,
)
from nesp_s2l2.stokes import safe_divide, safe_sqrt

__all__ = [
    "NUM_S2L2",
    "spin2_harmonics",
    "to_s2l2",
    "from_s2l2",
    "s2l2_distance",
    "dop",
    "interpolate",
    "S2L2Inv",
]

NUM_S2L2 = 12
_SQRT_3_2 = math.sqrt(1.5)


def _spin2_terms(frame: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """2·₂Y₂ₘ(F)/K for m = −2..2 as five (real, imag) pairs of ``(...)`` tensors.

    With A = 2^{1/2}·a = u + i v, B = 2^{1/2}·b = p + i q and Z = 2^{1/2}·m_z = x_z + i y_z
    (u = x_x + y_y, v = y_x − x_y, p = x_x − y_y, q = y_x + x_y), the terms are
    A²/2, A Z, sqrt(3/2) Z², −B Z, B²/2, i.e. twice ₂Y₂ₘ/K. The common factor ½ is applied
    once by the callers. Kept unstacked and fused (``addcmul``): this is the hot path of
    ``to_s2l2`` / ``from_s2l2`` and avoids ``(..., 5)`` temporaries.
    """
    x0, x1, x2 = frame[..., :, 0].unbind(-1)
    y0, y1, y2 = frame[..., :, 1].unbind(-1)
    x2 = x2.contiguous()  # read by ten kernels below; strided reads cost ~1.5x on CPU
    y2 = y2.contiguous()
    u = x0 + y1
    v = y0 - x1
    p = x0 - y1
    q = y0 + x1
    return [
        (0.5 * torch.addcmul(u * u, v, v, value=-1), u * v),
        (torch.addcmul(u * x2, v, y2, value=-1), torch.addcmul(u * y2, v, x2)),
        (_SQRT_3_2 * torch.addcmul(x2 * x2, y2, y2, value=-1), (2 * _SQRT_3_2) * (x2 * y2)),
        (torch.addcmul(q * y2, p, x2, value=-1), torch.addcmul(-(p * y2), q, x2, value=-1)),
        (0.5 * torch.addcmul(p * p, q, q, value=-1), p * q),
    ]


def spin2_harmonics(frame: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """₂Y₂ₘ(F) / K for m = −2..2 from the frame vectors (pole-free), K = sqrt(5/4π).

    Args:
        frame: ``(..., 3, 3)`` frames, columns x, y, z (not validated here).

    Returns:
        (real, imag), each ``(..., 5)`` ordered m = −2, −1, 0, 1, 2. Σ_m |·|² = 1.
    """
    terms = _spin2_terms(frame)
    real = 0.5 * torch.stack([re for re, _ in terms], dim=-1)
    imag = 0.5 * torch.stack([im for _, im in terms], dim=-1)
    return real, imag


@array_function
def to_s2l2(stokes: torch.Tensor, frame: torch.Tensor, *, validate: bool = True) -> torch.Tensor:
    """S2L2 parameters of Stokes vectors given in ``frame``.

    Args:
        stokes: ``(..., 4)`` Stokes vectors relative to ``frame``.
        frame: ``(..., 3, 3)`` frames (columns x, y, z; z = propagation); batch shapes
            broadcast with ``stokes``.
        validate: check values (finite, orthonormal, right-handed); shapes always checked.

    Returns:
        ``(..., 12)`` S2L2 parameters [r0 .. r11] (layout in the module docstring).
    """
    check_trailing("stokes", stokes, (4,), "(..., 4)")
    check_frame("frame", frame, validate)
    broadcast_batch({"stokes": (stokes, 1), "frame": (frame, 2)})
    if validate:
        check_finite("stokes", stokes)
    terms = _spin2_terms(frame)
    s0, c_re, c_im, s3 = stokes.unbind(-1)
    c_re = 0.5 * c_re  # the ½ of _spin2_terms
    c_im = 0.5 * c_im
    parts = [s0]
    for t_re, t_im in terms:
        # c · conj(Y): real = c_re Y_re + c_im Y_im, imag = c_im Y_re − c_re Y_im.
        parts.append(torch.addcmul(c_re * t_re, c_im, t_im))
        parts.append(torch.addcmul(c_im * t_re, c_re, t_im, value=-1))
    parts.append(s3)
    return torch.stack(torch.broadcast_tensors(*parts), dim=-1)


@array_function
def from_s2l2(r: torch.Tensor, frame: torch.Tensor, *, validate: bool = True) -> torch.Tensor:
    """S2L2Inv: Stokes vectors in ``frame`` from S2L2 parameters.

    Args:
        r: ``(..., 12)`` S2L2 parameters.
        frame: ``(..., 3, 3)`` frames in which to express the result (its z is the ray
            direction the parameters are read at); batch shapes broadcast with ``r``.
        validate: check values; shapes always checked.

    Returns:
        ``(..., 4)`` Stokes vectors in ``frame``. Outside the image of S2L2 this is the
        orthogonal projection onto the Stokes space of z (the adjoint), not an inverse.
    """
    check_trailing("r", r, (NUM_S2L2,), "(..., 12)")
    check_frame("frame", frame, validate)
    broadcast_batch({"r": (r, 1), "frame": (frame, 2)})
    if validate:
        check_finite("r", r)
    terms = _spin2_terms(frame)
    comps = r.unbind(-1)
    # σ = Σ_m R_m Y_m, R_m = r_{2m+5} + i r_{2m+6}; accumulated with fused multiply-adds.
    s1 = s2 = None
    for k, (t_re, t_im) in enumerate(terms):
        r_re, r_im = comps[2 * k + 1], comps[2 * k + 2]
        if s1 is None or s2 is None:
            s1 = torch.addcmul(r_re * t_re, r_im, t_im, value=-1)
            s2 = torch.addcmul(r_re * t_im, r_im, t_re)
        else:
            s1 = torch.addcmul(torch.addcmul(s1, r_re, t_re), r_im, t_im, value=-1)
            s2 = torch.addcmul(torch.addcmul(s2, r_re, t_im), r_im, t_re)
    assert s1 is not None and s2 is not None
    parts = (comps[0], 0.5 * s1, 0.5 * s2, comps[11])  # the ½ of _spin2_terms
    return torch.stack(torch.broadcast_tensors(*parts), dim=-1)


def _broadcast_last(*parts: torch.Tensor) -> list[torch.Tensor]:
    """Broadcast the batch dims of tensors that differ in their last dim only."""
    batch = torch.broadcast_shapes(*(p.shape[:-1] for p in parts))
    return [p.expand(*batch, p.shape[-1]) for p in parts]


@array_function
def s2l2_distance(
    s: torch.Tensor,
    frame_s: torch.Tensor,
    t: torch.Tensor,
    frame_t: torch.Tensor,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """Frame-free distance ‖S2L2(s; F_s) − S2L2(t; F_t)‖₂ between Stokes vectors of two rays.

    Args:
        s, t: ``(..., 4)`` Stokes vectors in ``frame_s`` / ``frame_t`` (``(..., 3, 3)``).

    Returns:
        ``(...)`` distances; invariant under any common rotation of both rays and under a
        change of frame about each ray's z. Gradient is finite (0) at zero distance.
    """
    for name, stokes, frame_name, frame in (
        ("s", s, "frame_s", frame_s),
        ("t", t, "frame_t", frame_t),
    ):
        check_trailing(name, stokes, (4,), "(..., 4)")
        check_frame(frame_name, frame, validate)
        if validate:
            check_finite(name, stokes)
    broadcast_batch({"s": (s, 1), "frame_s": (frame_s, 2), "t": (t, 1), "frame_t": (frame_t, 2)})
    rs = to_s2l2(s, frame_s, validate=False)
    rt = to_s2l2(t, frame_t, validate=False)
    return safe_sqrt(((rs - rt) ** 2).sum(-1))


@array_function
def dop(r: torch.Tensor) -> torch.Tensor:
    """Degree of polarization from S2L2 parameters (paper Eq. 18).

    DoP = sqrt(Σ_{i=1..11} r_i²) / r0, 0 where r0 = 0. Valid ONLY for ``r`` inside the
    image S2L2(S) (e.g. what ``to_s2l2`` returns): an arbitrary 12-vector, such as a
    network output or an interpolated value, does not correspond to one Stokes vector and
    this ratio then over-estimates the DoP of S2L2Inv(r; F).

    Args:
        r: ``(..., 12)``. Returns: ``(...)``.
    """
    check_trailing("r", r, (NUM_S2L2,), "(..., 12)")
    return safe_divide(safe_sqrt((r[..., 1:] ** 2).sum(-1)), r[..., 0])


@array_function
def interpolate(
    stokes: torch.Tensor,
    frames: torch.Tensor,
    weights: torch.Tensor,
    frame_out: torch.Tensor,
    renormalize: bool = False,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """Frame-free interpolation of Stokes vectors of N rays (paper Eq. 23/24).

    S2L2Inv(Σ_i w_i S2L2(s_i; F_i); F_out). With ``renormalize=True`` the spin-2 part
    r1..r10 of the sum is divided by λ = |Σ_i w_i z_i| (z_i the frames' propagation
    directions), which matches parallel transport to O(δ⁴) for neighbouring rays.

    Args:
        stokes: ``(N, ..., 4)`` Stokes vectors, each in its own frame.
        frames: ``(N, ..., 3, 3)`` their frames.
        weights: ``(N, ...)`` interpolation weights (not required to sum to 1).
        frame_out: ``(..., 3, 3)`` frame of the output (its z is the target direction).
        renormalize: divide the spin-2 part by the interpolated direction's norm.

    Returns:
        ``(..., 4)`` interpolated Stokes vectors in ``frame_out``.
    """
    check_trailing("stokes", stokes, (4,), "(N, ..., 4)")
    check_frame("frames", frames, validate)
    check_frame("frame_out", frame_out, validate)
    if not isinstance(weights, torch.Tensor):
        raise ValueError("weights: expected an array of shape (N, ...)")
    if stokes.dim() < 2 or frames.dim() < 3 or weights.dim() < 1:
        raise ValueError(
            "interpolate: stokes (N, ..., 4), frames (N, ..., 3, 3) and weights (N, ...) need "
            f"a leading N axis; got {tuple(stokes.shape)}, {tuple(frames.shape)}, "
            f"{tuple(weights.shape)}"
        )
    broadcast_batch({"stokes": (stokes, 1), "frames": (frames, 2), "weights": (weights, 0)})
    if validate:
        check_finite("stokes", stokes)
        check_finite("weights", weights)
    r = to_s2l2(stokes, frames, validate=False)  # (N, ..., 12)
    summed = (weights.unsqueeze(-1) * r).sum(0)
    if renormalize:
        z = (weights.unsqueeze(-1) * frames[..., :, 2]).sum(0)
        lam = torch.linalg.vector_norm(z, dim=-1, keepdim=True)
        spin = safe_divide(summed[..., 1:11], lam)
        summed = torch.cat(_broadcast_last(summed[..., :1], spin, summed[..., 11:]), dim=-1)
    broadcast_batch({"interpolated": (summed, 1), "frame_out": (frame_out, 2)})
    return from_s2l2(summed, frame_out, validate=False)


class S2L2Inv(nn.Module):
    """Differentiable S2L2Inv layer: (r, frame) → Stokes in ``frame``.

    ``forward(r, frame)`` takes ``r`` ``(..., 12)`` (e.g. a network's composited output per
    colour channel, ``(B, C, 12)``) and frames ``(..., 3, 3)`` that broadcast with it (e.g.
    ``(B, 1, 3, 3)`` camera frames), and returns ``(..., 4)``. No parameters.

    Args:
        validate: check frame values on every call (off by default: the hot path of
            training; construct with ``validate=True`` while debugging).
    """

    def __init__(self, validate: bool = False) -> None:
        super().__init__()
        self.validate = validate

    def forward(self, r: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
        return from_s2l2(r, frame, validate=self.validate)

    def extra_repr(self) -> str:
        return f"validate={self.validate}"
