"""Polarized spherical harmonics (PSH, Yi et al. 2024): the frequency-domain baseline.

A Stokes-vector field over propagation directions is expanded as

    s0(ω) = Σ a⁰_lm  Y_lm(ω),   s3(ω) = Σ a³_lm Y_lm(ω),   (s1 + i s2)(F) = Σ a²_lm ₂Y_lm(F),

where ₂Y_lm is the spin-weight-2 spherical harmonic evaluated at a frame F (a rotation):
``spherical``'s convention, sY_lm(R) = (−1)^s sqrt((2l+1)/4π) D^l_{m,−s}(R), the one
:mod:`nesp_s2l2.s2l2` uses for l = 2. Under F → F·Rz(ψ) both c = s1 + i s2 and ₂Y_lm pick up
e^{−2iψ}, so c · conj(₂Y_lm(F)) does not depend on the frame: coefficients are projected by
solid-angle-weighted quadrature over the source pixels in their own frames, and evaluated at
the target pixels in theirs.

The harmonics are computed here in torch (``spherical`` is only a test oracle): Wigner-d
functions by the stable three-term recursion in l, e^{imφ}, and the spin phase of F relative
to the θφ frame, so any frame (cubemap, camera, θφ) is handled exactly.
"""

from __future__ import annotations

import math

import torch

from nesp_s2l2.frames import spin_phase, theta_phi_frame

__all__ = ["spin_weighted_harmonics", "project", "evaluate", "num_coefficients"]


def num_coefficients(order: int) -> int:
    """Number of (l, m) pairs for l = 0..order: (order + 1)²."""
    return (order + 1) ** 2


def _wigner_d_column(order: int, k: int, beta: torch.Tensor) -> torch.Tensor:
    """d^l_{m,k}(β) for l = 0..order, m = −l..l, one fixed k: ``(N, (order+1)²)``.

    Flat index l² + l + m (entries with l < |k| are 0). Starting values at l0 = max(|m|, |k|)
    from the one-term Wigner formula; higher l by the three-term recursion
    d^l = l(2l−1)/sqrt((l²−m²)(l²−k²)) · [(cosβ − mk/(l(l−1))) d^{l−1}
          − sqrt(((l−1)²−m²)((l−1)²−k²))/((l−1)(2l−1)) d^{l−2}].
    """
    n = beta.shape[0]
    # Filled row by row (one (l, m) at a time), so store it (lm, N) and return the transpose.
    out = torch.zeros(num_coefficients(order), n, dtype=beta.dtype, device=beta.device)
    cos_b = torch.cos(beta)
    c_half, s_half = torch.cos(beta / 2), torch.sin(beta / 2)
    for m in range(-order, order + 1):
        l0 = max(abs(m), abs(k))
        if l0 > order:
            continue
        # One-term Wigner formula at j = l0 (d^j_{m'm} with m' = m, m = k here).
        j, mp, mm = l0, m, k
        s_lo, s_hi = max(0, mm - mp), min(j + mm, j - mp)
        terms = torch.zeros_like(beta)
        for s in range(s_lo, s_hi + 1):
            log_c = 0.5 * (
                math.lgamma(j + mp + 1)
                + math.lgamma(j - mp + 1)
                + math.lgamma(j + mm + 1)
                + math.lgamma(j - mm + 1)
            ) - (
                math.lgamma(j + mm - s + 1)
                + math.lgamma(s + 1)
                + math.lgamma(mp - mm + s + 1)
                + math.lgamma(j - mp - s + 1)
            )
            sign = -1.0 if (mp - mm + s) % 2 else 1.0
            power_c, power_s = 2 * j + mm - mp - 2 * s, mp - mm + 2 * s
            terms = terms + sign * math.exp(log_c) * c_half**power_c * s_half**power_s
        prev2 = torch.zeros_like(beta)
        prev1 = terms
        out[l0 * l0 + l0 + m] = prev1
        for ell in range(l0 + 1, order + 1):
            a = ell * (2 * ell - 1) / math.sqrt((ell * ell - m * m) * (ell * ell - k * k))
            mk = m * k / (ell * (ell - 1)) if m * k else 0.0
            b = (
                math.sqrt(((ell - 1) ** 2 - m * m) * ((ell - 1) ** 2 - k * k))
                / ((ell - 1) * (2 * ell - 1))
                if ell > 1
                else 0.0
            )
            cur = a * ((cos_b - mk) * prev1 - b * prev2)
            out[ell * ell + ell + m] = cur
            prev2, prev1 = prev1, cur
    return out.T


def spin_weighted_harmonics(
    spin: int, order: int, frames: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """sY_lm(F) for l = 0..order, m = −l..l at frames ``(N, 3, 3)``, spin 0 or 2.

    ``spherical``'s convention (module docstring); spin 0 depends on the frame's z only.

    Returns:
        (real, imag), each ``(N, (order+1)²)`` float64, flat index l² + l + m.
    """
    if spin not in (0, 2):
        raise ValueError(f"spin: only spin weights 0 and 2 are needed here, got {spin}")
    if order < 0:
        raise ValueError(f"order: must be >= 0, got {order}")
    frames = frames.to(torch.float64)
    z = frames[:, :, 2]
    theta = torch.atan2(torch.sqrt(z[:, 0] ** 2 + z[:, 1] ** 2), z[:, 2])
    phi = torch.atan2(z[:, 1], z[:, 0])
    # θφ frame at the pole uses φ = 0 (nesp_s2l2.frames); match it so F_θφ is consistent.
    phi = torch.where((z[:, 0] ** 2 + z[:, 1] ** 2) > 0, phi, torch.zeros_like(phi))
    d = _wigner_d_column(order, -spin, theta).T  # (lm, N): rows are contiguous
    dev = frames.device
    ell = torch.tensor(
        [l for l in range(order + 1) for _ in range(2 * l + 1)], dtype=torch.float64, device=dev
    )
    m = torch.tensor(
        [mm for l in range(order + 1) for mm in range(-l, l + 1)], dtype=torch.float64, device=dev
    )
    norm = (-1.0) ** spin * torch.sqrt((2 * ell + 1) / (4 * math.pi))
    amp = norm[:, None] * d  # Y at the θφ frame = amp · e^{i m φ}, (lm, N)
    # Phases for the 2L+1 distinct m only, then spread over (l, m).
    ms = torch.arange(-order, order + 1, dtype=torch.float64, device=dev)
    ang = ms[:, None] * phi[None, :]
    if spin:
        # F = F_θφ·Rz(ψ): Y(F) = Y(F_θφ) · e^{−isψ} = Y(F_θφ) · (p + iq)^s, p + iq = e^{−iψ}.
        p, q = spin_phase(frames, theta_phi_frame(z, validate=False))
        ang = ang + spin * torch.atan2(q, p)[None, :]
    row = (m + order).long()
    return (amp * torch.cos(ang)[row]).T, (amp * torch.sin(ang)[row]).T


def _chunk(chunk: int, order: int) -> int:
    """Points per block so that one (N, (L+1)²) float64 array stays under 64 MiB."""
    return max(64, min(chunk, (1 << 23) // num_coefficients(order)))


def project(
    stokes: torch.Tensor,
    frames: torch.Tensor,
    solid_angles: torch.Tensor,
    order: int,
    chunk: int = 8192,
) -> torch.Tensor:
    """PSH coefficients of a sampled Stokes field by solid-angle quadrature.

    Args:
        stokes: ``(N, C, 4)`` Stokes vectors in ``frames``.
        frames: ``(N, 3, 3)`` their frames (z = propagation direction).
        solid_angles: ``(N,)`` quadrature weights (pixel solid angles, summing to 4π).
        order: maximum degree L.
        chunk: pixels per block (bounds memory).

    Returns:
        ``(C, 3, (L+1)², 2)`` coefficients [channel, (s0, s3, s1+is2), lm, (re, im)].
    """
    stokes = stokes.to(torch.float64)
    nc = stokes.shape[1]
    coef = torch.zeros(nc, 3, num_coefficients(order), 2, dtype=torch.float64, device=stokes.device)
    chunk = _chunk(chunk, order)
    for start in range(0, stokes.shape[0], chunk):
        s = stokes[start : start + chunk]
        f = frames[start : start + chunk]
        w = solid_angles[start : start + chunk].to(torch.float64)[:, None]
        y0r, y0i = spin_weighted_harmonics(0, order, f)
        y2r, y2i = spin_weighted_harmonics(2, order, f)
        ws = w[:, :, None] * s  # (n, C, 4) ... conj(Y) sums: Σ w s (Yr − i Yi)
        for slot, k in ((0, 0), (1, 3)):
            coef[:, slot, :, 0] += ws[:, :, k].T @ y0r
            coef[:, slot, :, 1] -= ws[:, :, k].T @ y0i
        cr, ci = ws[:, :, 1].T, ws[:, :, 2].T
        coef[:, 2, :, 0] += cr @ y2r + ci @ y2i
        coef[:, 2, :, 1] += ci @ y2r - cr @ y2i
    return coef


def evaluate(coef: torch.Tensor, frames: torch.Tensor, chunk: int = 8192) -> torch.Tensor:
    """Stokes vectors in ``frames`` ``(N, 3, 3)`` from PSH coefficients: ``(N, C, 4)``."""
    order = math.isqrt(coef.shape[2]) - 1
    out = []
    chunk = _chunk(chunk, order)
    for start in range(0, frames.shape[0], chunk):
        f = frames[start : start + chunk]
        y0r, y0i = spin_weighted_harmonics(0, order, f)
        y2r, y2i = spin_weighted_harmonics(2, order, f)
        s0 = y0r @ coef[:, 0, :, 0].T - y0i @ coef[:, 0, :, 1].T
        s3 = y0r @ coef[:, 1, :, 0].T - y0i @ coef[:, 1, :, 1].T
        s1 = y2r @ coef[:, 2, :, 0].T - y2i @ coef[:, 2, :, 1].T
        s2 = y2r @ coef[:, 2, :, 1].T + y2i @ coef[:, 2, :, 0].T
        out.append(torch.stack((s0, s1, s2, s3), dim=-1))
    return torch.cat(out, 0)
