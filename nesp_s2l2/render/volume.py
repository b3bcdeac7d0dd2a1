"""Volume-rendering weights and compositing (emission–absorption), on packed samples.

Packed layout (as nerfacc): M samples of N rays, ``ray_indices (M,)`` sorted ascending, the
samples of one ray in order of increasing distance. For sample i of a ray with densities σ
and interval lengths δ:

    α_i = 1 − exp(−σ_i δ_i),   T_i = exp(−Σ_{j<i} σ_j δ_j),   w_i = T_i α_i,

and the ray's remaining transmittance after its last sample is T_N = exp(−Σ_j σ_j δ_j) — the
weight of whatever lies behind (the background). Σ_i w_i + T_N = 1 exactly.

:func:`distortion` is mip-NeRF 360's distortion loss of the weights along each ray (eq. 15 of
Barron et al. 2022), in O(M) with segmented cumulative sums (their eq. 16's form).
"""

from __future__ import annotations

import torch

__all__ = [
    "render_weights",
    "render_weights_dense",
    "transmittance_before",
    "accumulate",
    "distortion",
]


def _check_packed(sigmas, deltas, ray_indices) -> None:
    if not sigmas.shape == deltas.shape == ray_indices.shape or sigmas.dim() != 1:
        raise ValueError(
            "sigmas, deltas, ray_indices: expected equal (M,) shapes, got "
            f"{tuple(sigmas.shape)}, {tuple(deltas.shape)}, {tuple(ray_indices.shape)}"
        )


def _depth_before(tau: torch.Tensor, ray_indices: torch.Tensor, num_rays: int) -> torch.Tensor:
    """Σ_{j<i} τ_j within each ray, as a float64 segmented exclusive cumulative sum ``(M,)``
    (``tau`` ``(M,)`` or ``(M, K)``: K sums at once)."""
    csum = torch.cumsum(tau.double(), 0)
    exclusive = csum - tau.double()
    counts = torch.bincount(ray_indices, minlength=num_rays)
    starts = torch.cumsum(counts, 0) - counts  # first sample of each ray (or M)
    first = exclusive[starts.clamp(max=tau.shape[0] - 1)]
    return exclusive - first[ray_indices]


def render_weights(
    sigmas: torch.Tensor, deltas: torch.Tensor, ray_indices: torch.Tensor, num_rays: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Weights of packed samples and the final transmittance of each ray.

    Args:
        sigmas: ``(M,)`` densities σ ≥ 0.
        deltas: ``(M,)`` interval lengths δ (world units).
        ray_indices: ``(M,)`` int64 ray of each sample, sorted ascending.
        num_rays: N.

    Returns:
        (weights ``(M,)``, transmittance ``(N,)`` after the last sample; 1 for rays without
        samples). The per-ray exclusive optical depth is a float64 segmented cumulative sum, so
        the result does not lose precision over long packed batches.
    """
    _check_packed(sigmas, deltas, ray_indices)
    tau = sigmas * deltas  # (M,) optical thickness of each interval
    if tau.numel() == 0:
        return tau, torch.ones(num_rays, dtype=sigmas.dtype, device=sigmas.device)
    trans = torch.exp(-_depth_before(tau, ray_indices, num_rays).to(sigmas.dtype))
    weights = trans * (1.0 - torch.exp(-tau))
    total = torch.zeros(num_rays, dtype=torch.float64, device=sigmas.device)
    total.index_add_(0, ray_indices, tau.double())
    return weights, torch.exp(-total).to(sigmas.dtype)


def transmittance_before(
    sigmas: torch.Tensor, deltas: torch.Tensor, ray_indices: torch.Tensor, num_rays: int
) -> torch.Tensor:
    """T_i = exp(−Σ_{j<i} σ_j δ_j) of packed samples ``(M,)``: the light that reaches sample i
    (layout as :func:`render_weights`)."""
    _check_packed(sigmas, deltas, ray_indices)
    if sigmas.numel() == 0:
        return sigmas
    tau = sigmas * deltas
    return torch.exp(-_depth_before(tau, ray_indices, num_rays).to(sigmas.dtype))


def render_weights_dense(
    sigmas: torch.Tensor, deltas: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The same for a dense ``(N, S)`` layout: (weights ``(N, S)``, transmittance ``(N,)``)."""
    tau = sigmas * deltas
    depth = torch.cumsum(tau, -1)
    trans = torch.exp(-(depth - tau))
    return trans * (1.0 - torch.exp(-tau)), torch.exp(-depth[..., -1])


def accumulate(
    values: torch.Tensor, weights: torch.Tensor, ray_indices: torch.Tensor, num_rays: int
) -> torch.Tensor:
    """Σ_i w_i v_i per ray: ``values (M, K)``, ``weights (M,)`` → ``(N, K)``."""
    out = values.new_zeros((num_rays, values.shape[-1]))
    return out.index_add(0, ray_indices, weights.unsqueeze(-1) * values)


def distortion(
    weights: torch.Tensor, spans: torch.Tensor, ray_indices: torch.Tensor, num_rays: int
) -> torch.Tensor:
    """mip-NeRF 360's distortion loss of each ray ``(N,)`` (layout as :func:`render_weights`):

        L = Σ_i Σ_j w_i w_j |m_i − m_j| + ⅓ Σ_i w_i² (e_i − b_i),

    the bins [b_i, e_i] (``spans`` ``(M, 2)``, on the ray's normalized axis s, in order along
    the ray and not overlapping), their midpoints m_i, the weights w_i ``(M,)``. It is the
    weights' spread along the ray: small when they gather in one short stretch (a surface),
    large for a fog spread along it. The double sum is 2 Σ_i w_i (m_i W_i − (wm)_i), with
    W_i, (wm)_i the exclusive cumulative sums of w and w·m within the ray, so it costs O(M);
    float64 sums. 0 for rays without samples. Differentiable in the weights."""
    if spans.shape != (*weights.shape, 2) or weights.dim() != 1:
        raise ValueError(
            f"weights, spans: expected (M,) and (M, 2), got {tuple(weights.shape)} and "
            f"{tuple(spans.shape)}"
        )
    _check_packed(weights, weights, ray_indices)
    out = torch.zeros(num_rays, dtype=torch.float64, device=weights.device)
    if weights.numel() == 0:
        return out.to(weights.dtype)
    w = weights.double()
    begin, end = spans.double().unbind(-1)
    mid = 0.5 * (begin + end)
    before = _depth_before(torch.stack((w, w * mid), -1), ray_indices, num_rays)  # (M, 2)
    inter = 2.0 * w * (mid * before[:, 0] - before[:, 1])
    intra = w * w * (end - begin) / 3.0
    return out.index_add(0, ray_indices, inter + intra).to(weights.dtype)
