"""Polarimetric output heads: raw network outputs → compositable quantity → camera Stokes.

A head turns the ``num_outputs`` raw outputs of a network at one sample into the quantity
that is composited along the ray (:meth:`PolarHead.linear`, ``(..., K)``), and the composited
quantity into Stokes vectors in the ray's camera frame (:meth:`PolarHead.to_camera`,
``(..., C, 4)``). All samples of a ray share its propagation direction, so compositing with
non-negative volume weights is linear in that direction's fibre for every head.

Heads (``C`` colour channels, outputs ordered channel-major):

- ``s2l2`` — 12 S2L2 values per channel, composited in S2L2 space and turned into camera-
  frame Stokes by :class:`nesp_s2l2.s2l2.S2L2Inv`. No world frame field anywhere.
- ``duff`` — NeSpoF's (s0, DoP, χ, ψ) per channel → Stokes in the Duff et al. frame of the
  world propagation direction, composited there, rotated to the camera frame. Jumps where
  rays cross the world xy-plane (the Duff frame's seam).
- ``duff_linear`` — Stokes output linearly in the Duff frame (NeSpoF's non-intermediate
  mode): the same seam without the angle-wrapping streaks of ψ.
- ``theta_phi`` — the (s0, DoP, χ, ψ) parameterization in the θφ frame (singular at ±z).

Physical validity (s0 ≥ 0, DoP ≤ 1) of every output:

- ``s2l2``: r0 = s0 = softplus(a0); the polarized part p = (r1 … r11) = s0 · v / sqrt(1 + |v|²)
  for the raw 11-vector v, so |p| < s0. S2L2Inv at any frame is the adjoint of an isometry
  onto the polarized fibre, so |(s1, s2, s3)| ≤ |p| < s0 (Cauchy–Schwarz with
  Σ_m |₂Y₂ₘ|² = 5/4π), and compositing (a non-negative sum) preserves s0 ≥ |(s1, s2, s3)|.
- ``duff`` / ``theta_phi``: s0 = softplus(a0), DoP = sigmoid(a1), χ = (π/4)·tanh(a2),
  ψ = π·sigmoid(a3) (NeSpoF's ψ ∈ (0, π), which wraps), Stokes
  s0·(1, DoP cos2χ cos2ψ, DoP cos2χ sin2ψ, DoP sin2χ).
- ``duff_linear``: s0 = softplus(a0), (s1, s2, s3) = s0 · v / sqrt(1 + |v|²).

Compositing valid Stokes vectors of one direction with non-negative weights keeps them valid.
"""

from __future__ import annotations

import functools
import math

import torch
from torch import nn
from torch.nn import functional as F

from nesp_s2l2.frames import duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.render.volume import accumulate
from nesp_s2l2.s2l2 import NUM_S2L2, S2L2Inv

__all__ = [
    "HEAD_NAMES",
    "PolarHead",
    "S2L2Head",
    "AngleHead",
    "LinearFrameHead",
    "build_head",
    "singular_set",
]

HEAD_NAMES = ("s2l2", "duff", "duff_linear", "theta_phi")

_FRAME_FIELDS = {"duff": duff_frame, "theta_phi": theta_phi_frame}


class _BoundedStokes(torch.autograd.Function):
    """[s0, s0 · v / sqrt(1 + |v|²)] with s0 = softplus(a0), of raw a = [a0, v] ``(..., 1 + n)``,
    with a hand-written backward (one pass, few temporaries: the head is a sizeable share of
    a training step). With r = (1 + |v|²)^(−1/2), c = s0 r and incoming gradients (g0, g):

        ∂/∂v = c g − c r² (v·g) v,     ∂/∂a0 = sigmoid(a0) (g0 + r (v·g)).
    """

    @staticmethod
    def forward(ctx, a: torch.Tensor) -> torch.Tensor:
        a0, v = a[..., :1].contiguous(), a[..., 1:]  # softplus is ~7x slower when strided
        s0 = F.softplus(a0)
        r = torch.rsqrt(1.0 + (v * v).sum(-1, keepdim=True))
        c = s0 * r
        out = torch.empty_like(a)
        out[..., :1] = s0
        torch.mul(v, c, out=out[..., 1:])
        ctx.save_for_backward(v, torch.sigmoid(a0), r, c)
        return out

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        v, ds0, r, c = ctx.saved_tensors
        g0, g = grad[..., :1], grad[..., 1:]
        vg = (v * g).sum(-1, keepdim=True)
        out = grad.new_empty(grad.shape)
        out[..., :1] = ds0 * torch.addcmul(g0, r, vg)
        torch.mul(g, c, out=out[..., 1:])
        out[..., 1:].addcmul_(v, c * r * r * vg, value=-1.0)
        return out


def _bounded_stokes(a: torch.Tensor) -> torch.Tensor:
    """``(..., 1 + n)`` raw → [s0, polarized part of norm < s0]: s0 = softplus(a0), the rest
    s0 · v / sqrt(1 + |v|²)."""
    return _BoundedStokes.apply(a)


@functools.lru_cache(maxsize=32)
def _selectors(
    per_channel: int, channels: int, device: torch.device, dtype: torch.dtype
) -> tuple[torch.Tensor, torch.Tensor]:
    """(S ``(C, C·P)``, Sᵀ contiguous): the 0/1 matrix whose row c marks the polarized entries
    1 … P−1 of channel c in a channel-major row of C·P values (P = ``per_channel``)."""
    k = torch.arange(channels * per_channel, device=device)
    c = torch.arange(channels, device=device)[:, None]
    select = ((k // per_channel == c) & (k % per_channel != 0)).to(dtype)
    return select, select.T.contiguous()


class _BoundedComposite(torch.autograd.Function):
    """Σ_i w_i · bounded(a_i) per ray: :func:`_bounded_stokes` of every channel of packed raw
    outputs ``a`` ``(M, C·P)`` composited with weights ``w`` ``(M,)`` into ``(N, C·P)``, fused.

    The unfused chain (the head's map, then :func:`nesp_s2l2.render.accumulate`) makes about
    twice as many passes over the ``(M, C·P)`` samples, and its per-channel reductions and
    broadcasts over ``(M, C, P)`` views run far slower than whole-row ones on a CPU. Here every
    per-channel quantity is an ``(M, C)`` matrix, reduced from and spread back to the rows by
    one small matmul with the 0/1 selector S ``(C, C·P)`` of the polarized entries. With
    r = (1 + |v|²)^(−1/2), c = s0 r per channel and G the ray gradient of each sample:

        ∂/∂v = w c (g − r² (v·g) v),   ∂/∂a0 = w sigmoid(a0) (g0 + r (v·g)),
        ∂/∂w = Σ_c g0 s0 + c (v·g).
    """

    @staticmethod
    def forward(ctx, a, w, ray_indices, num_rays, per_channel):
        p = int(per_channel)
        select, select_t = _selectors(p, a.shape[-1] // p, a.device, a.dtype)
        s0_raw = a[:, ::p].contiguous()  # (M, C)
        s0 = F.softplus(s0_raw)
        r = torch.rsqrt(1.0 + (a * a) @ select_t)
        c = s0 * r
        w_col = w[:, None]
        y = a * ((w_col * c) @ select)  # polarized entries w c v; zero at the s0 entries
        y[:, ::p] = w_col * s0
        out = a.new_zeros((num_rays, a.shape[-1])).index_add_(0, ray_indices, y)
        ctx.save_for_backward(a, w, ray_indices, s0, torch.sigmoid(s0_raw), r, c)
        ctx.selectors = select, select_t
        ctx.per_channel = p
        return out

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_out):
        a, w, ray_indices, s0, ds0, r, c = ctx.saved_tensors
        select, select_t = ctx.selectors
        p = ctx.per_channel
        g = grad_out.index_select(0, ray_indices)  # (M, C·P) gradient reaching each sample
        vg = (g * a) @ select_t  # (M, C): v·g per channel
        g0 = g[:, ::p]
        grad_w = None
        if ctx.needs_input_grad[1]:  # Σ over channels as a product with ones: a fast reduction
            grad_w = torch.addcmul(g0 * s0, c, vg) @ select_t.new_ones(select_t.shape[1])
        grad_a = None
        if ctx.needs_input_grad[0]:
            w_col = w[:, None]
            wc = w_col * c
            grad_a = g * (wc @ select)
            grad_a.addcmul_(a, (wc * r * r * vg) @ select, value=-1.0)
            grad_a[:, ::p] = w_col * ds0 * torch.addcmul(g0, r, vg)
        return grad_a, grad_w, None, None, None


class PolarHead(nn.Module):
    """Base class: ``num_outputs`` raw values per sample → ``K`` compositable → ``(C, 4)``.

    Attributes:
        name: head name (one of :data:`HEAD_NAMES`).
        channels: colour channels C.
        num_outputs: raw network outputs per sample (all channels).
        num_linear: K, size of the per-sample compositable quantity (all channels).
    """

    name: str = ""
    per_channel: int = 4

    def __init__(self, channels: int = 3) -> None:
        super().__init__()
        if int(channels) < 1:
            raise ValueError(f"channels: must be a positive integer, got {channels}")
        self.channels = int(channels)

    @property
    def num_outputs(self) -> int:
        return self.per_channel * self.channels

    @property
    def num_linear(self) -> int:
        return self.per_channel * self.channels

    def _split(self, raw: torch.Tensor) -> torch.Tensor:
        if raw.shape[-1] != self.num_outputs:
            raise ValueError(
                f"raw: head {self.name!r} with {self.channels} channels expects "
                f"(..., {self.num_outputs}) outputs, got {tuple(raw.shape)}"
            )
        return raw.unflatten(-1, (self.channels, self.per_channel))

    def linear(self, raw: torch.Tensor, directions: torch.Tensor) -> torch.Tensor:
        """Per-sample compositable quantity ``(..., K)`` from raw outputs ``(..., num_outputs)``.

        ``directions``: ``(..., 3)`` world PROPAGATION directions (= −camera ray direction).
        """
        raise NotImplementedError

    def composite(
        self,
        raw: torch.Tensor,
        directions: torch.Tensor,
        weights: torch.Tensor,
        ray_indices: torch.Tensor,
        num_rays: int,
    ) -> torch.Tensor:
        """Σ_i w_i · linear(raw_i) per ray, the volume-rendered head quantity of packed samples.

        Args:
            raw: ``(M, *, num_outputs)`` raw outputs of M samples (``*``: e.g. a wavelength
                axis, each slice a head input of its own).
            directions: ``(M, 3)`` world propagation directions of the samples.
            weights: ``(M,)`` volume-rendering weights; ray_indices ``(M,)`` as in
                :func:`nesp_s2l2.render.accumulate`.

        Returns:
            ``(N, prod(*)·K)``, the ``*`` slices in order (for one slice: ``(N, K)``).
        """
        shape = (raw.shape[0],) + (1,) * (raw.dim() - 2) + (3,)
        lin = self.linear(raw, directions.reshape(shape)).flatten(1)
        return accumulate(lin, weights, ray_indices, num_rays)

    def to_camera(
        self, linear: torch.Tensor, directions: torch.Tensor, camera_frames: torch.Tensor
    ) -> torch.Tensor:
        """Stokes ``(..., C, 4)`` in ``camera_frames`` ``(..., 3, 3)`` from ``(..., K)``."""
        raise NotImplementedError

    def forward(
        self, raw: torch.Tensor, directions: torch.Tensor, camera_frames: torch.Tensor
    ) -> torch.Tensor:
        """``to_camera(linear(raw, z), z, F)``: raw outputs straight to camera-frame Stokes."""
        return self.to_camera(self.linear(raw, directions), directions, camera_frames)

    def extra_repr(self) -> str:
        return f"channels={self.channels}"


class _BoundedCompositeMixin:
    """``composite`` of the heads whose per-sample map is :func:`_bounded_stokes` of each
    channel's ``per_channel`` outputs (``s2l2``, ``duff_linear``): :class:`_BoundedComposite`."""

    def composite(self, raw, directions, weights, ray_indices, num_rays):
        self._split(raw)  # shape check
        return _BoundedComposite.apply(
            raw.flatten(1), weights, ray_indices, num_rays, self.per_channel
        )


class S2L2Head(_BoundedCompositeMixin, PolarHead):
    """12 S2L2 values per channel; ``to_camera`` is S2L2Inv in the camera frame."""

    name = "s2l2"
    per_channel = NUM_S2L2

    def __init__(self, channels: int = 3) -> None:
        super().__init__(channels)
        self.inverse = S2L2Inv(validate=False)

    def linear(self, raw: torch.Tensor, directions: torch.Tensor | None = None) -> torch.Tensor:
        return _bounded_stokes(self._split(raw)).flatten(-2)

    def to_camera(
        self, linear: torch.Tensor, directions: torch.Tensor, camera_frames: torch.Tensor
    ) -> torch.Tensor:
        r = linear.unflatten(-1, (self.channels, NUM_S2L2))
        return self.inverse(r, camera_frames.unsqueeze(-3))


class _WorldFrameHead(PolarHead):
    """Stokes in a world frame field of the propagation direction, rotated to the camera."""

    frame_field: str = "duff"

    def world_frames(self, directions: torch.Tensor) -> torch.Tensor:
        """``(..., 3, 3)`` frames of the head's world frame field at ``directions``."""
        return _FRAME_FIELDS[self.frame_field](directions, validate=False)

    def stokes(self, raw: torch.Tensor) -> torch.Tensor:
        """``(..., C, 4)`` valid Stokes in the world frame from raw ``(..., 4C)``."""
        raise NotImplementedError

    def linear(self, raw: torch.Tensor, directions: torch.Tensor | None = None) -> torch.Tensor:
        return self.stokes(raw).flatten(-2)

    def to_camera(
        self, linear: torch.Tensor, directions: torch.Tensor, camera_frames: torch.Tensor
    ) -> torch.Tensor:
        s = linear.unflatten(-1, (self.channels, 4))
        world = self.world_frames(directions).unsqueeze(-3)
        return rotate_stokes(s, world, camera_frames.unsqueeze(-3), validate=False)

    def extra_repr(self) -> str:
        return f"channels={self.channels}, frame_field={self.frame_field!r}"


class _AngleComposite(torch.autograd.Function):
    """Σ_i w_i · Stokes(a_i) per ray for NeSpoF's angle parameterization (:class:`AngleHead`):
    raw ``a`` ``(M, C·4)`` → (s0, DoP, χ, ψ) → s0·(1, ρ cos2χ cos2ψ, ρ cos2χ sin2ψ, ρ sin2χ),
    composited with weights ``w`` ``(M,)`` into ``(N, C·4)``, fused with a hand-written
    backward (the autograd chain of the same map keeps a dozen ``(M, C)`` temporaries). With
    the gradient G = (g0 … g3) reaching a sample, h = cos2ψ g1 + sin2ψ g2 and the activations'
    derivatives s0' = sigmoid(a0) = 1 − exp(−s0), ρ' = ρ(1 − ρ), χ' = (π/4)(1 − tanh²a2),
    ψ' = πσ(1 − σ):

        ∂/∂a0 = w s0' (g0 + ρ (cos2χ h + sin2χ g3)),   ∂/∂a1 = w s0 ρ' (cos2χ h + sin2χ g3),
        ∂/∂a2 = 2 w s0 ρ χ' (cos2χ g3 − sin2χ h),
        ∂/∂a3 = 2 w s0 ρ cos2χ ψ' (cos2ψ g2 − sin2ψ g1),   ∂/∂w = Σ G · Stokes.
    """

    @staticmethod
    def forward(ctx, a, w, ray_indices, num_rays):
        m, k = a.shape
        s0, rho, chi, psi = AngleHead.angles(a.view(m, k // 4, 4))  # each (M, C)
        tanh_chi = chi * (4.0 / math.pi)  # χ = (π/4) tanh(a2), ψ = π sigmoid(a3)
        sig_psi = psi * (1.0 / math.pi)
        cos_chi, sin_chi = torch.cos(2.0 * chi), torch.sin(2.0 * chi)
        cos_psi, sin_psi = torch.cos(2.0 * psi), torch.sin(2.0 * psi)
        ws0 = s0 * w[:, None]
        lin = ws0 * rho
        lin_c = lin * cos_chi
        y = torch.stack((ws0, lin_c * cos_psi, lin_c * sin_psi, lin * sin_chi), dim=-1)
        out = a.new_zeros((num_rays, k)).index_add_(0, ray_indices, y.view(m, k))
        ctx.save_for_backward(
            w, ray_indices, s0, rho, tanh_chi, sig_psi, cos_chi, sin_chi, cos_psi, sin_psi
        )
        return out

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_out):
        w, ray_indices, s0, rho, tanh_chi, sig_psi, cos_chi, sin_chi, cos_psi, sin_psi = (
            ctx.saved_tensors
        )
        m, c = s0.shape
        g = grad_out.index_select(0, ray_indices).view(m, c, 4).movedim(-1, 0).contiguous()
        h = torch.addcmul(cos_psi * g[1], sin_psi, g[2])
        pol = torch.addcmul(cos_chi * h, sin_chi, g[3])  # (cos2χ h + sin2χ g3)
        grad_w = None
        if ctx.needs_input_grad[1]:  # G · Stokes = s0 (g0 + ρ pol), summed over channels
            grad_w = (s0 * torch.addcmul(g[0], rho, pol)).sum(-1)
        grad_a = None
        if ctx.needs_input_grad[0]:
            ws0 = s0 * w[:, None]
            wr = ws0 * rho
            grad = torch.empty((4, m, c), dtype=s0.dtype, device=s0.device)
            ds0 = -torch.expm1(-s0)  # sigmoid(a0) = 1 − exp(−softplus(a0))
            grad[0] = ds0 * w[:, None] * torch.addcmul(g[0], rho, pol)
            grad[1] = ws0 * rho * (1.0 - rho) * pol
            dchi = (0.5 * math.pi) * (1.0 - tanh_chi * tanh_chi)
            grad[2] = wr * dchi * torch.addcmul(cos_chi * g[3], sin_chi, h, value=-1.0)
            dpsi = (2.0 * math.pi) * sig_psi * (1.0 - sig_psi)
            grad[3] = wr * cos_chi * dpsi * torch.addcmul(cos_psi * g[2], sin_psi, g[1], value=-1.0)
            grad_a = grad.movedim(0, -1).reshape(m, c * 4)
        return grad_a, grad_w, None, None


class AngleHead(_WorldFrameHead):
    """NeSpoF's (s0, DoP, χ, ψ) per channel in a world frame field (Duff or θφ)."""

    def __init__(self, channels: int = 3, frame_field: str = "duff") -> None:
        super().__init__(channels)
        if frame_field not in _FRAME_FIELDS:
            raise ValueError(
                f"frame_field: expected one of {sorted(_FRAME_FIELDS)}, got {frame_field!r}"
            )
        self.frame_field = frame_field
        self.name = "duff" if frame_field == "duff" else "theta_phi"

    @staticmethod
    def angles(raw_c: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """(s0, DoP, χ, ψ) from raw ``(..., C, 4)``."""
        a = raw_c.movedim(-1, 0).contiguous()  # elementwise ops are much slower when strided
        s0 = F.softplus(a[0])
        rho = torch.sigmoid(a[1])
        chi = (0.25 * math.pi) * torch.tanh(a[2])
        psi = math.pi * torch.sigmoid(a[3])
        return s0, rho, chi, psi

    def composite(self, raw, directions, weights, ray_indices, num_rays):
        self._split(raw)  # shape check
        return _AngleComposite.apply(raw.flatten(1), weights, ray_indices, num_rays)

    def stokes(self, raw: torch.Tensor) -> torch.Tensor:
        s0, rho, chi, psi = self.angles(self._split(raw))
        lin = s0 * rho * torch.cos(2 * chi)
        return torch.stack(
            (s0, lin * torch.cos(2 * psi), lin * torch.sin(2 * psi), s0 * rho * torch.sin(2 * chi)),
            dim=-1,
        )


class LinearFrameHead(_BoundedCompositeMixin, _WorldFrameHead):
    """Stokes output linearly (bounded polarized part) in the Duff frame field."""

    name = "duff_linear"
    frame_field = "duff"

    def stokes(self, raw: torch.Tensor) -> torch.Tensor:
        return _bounded_stokes(self._split(raw))


def build_head(name: str, channels: int = 3) -> PolarHead:
    """The polarimetric head called ``name`` (``"s2l2"``, ``"duff"``, ``"duff_linear"``,
    ``"theta_phi"``) for ``channels`` colour channels."""
    if name == "s2l2":
        return S2L2Head(channels)
    if name == "duff":
        return AngleHead(channels, "duff")
    if name == "theta_phi":
        return AngleHead(channels, "theta_phi")
    if name == "duff_linear":
        return LinearFrameHead(channels)
    raise ValueError(f"head: unknown name {name!r}; expected one of {', '.join(HEAD_NAMES)}")


def singular_set(name: str) -> str:
    """Where the frame field a head depends on is singular: ``"duff_plane"`` or ``"poles"``.

    ``s2l2`` has none; its band metrics are measured at the Duff plane, the set the NeSpoF
    baseline it is compared with fails on.
    """
    if name not in HEAD_NAMES:
        raise ValueError(f"head: unknown name {name!r}; expected one of {', '.join(HEAD_NAMES)}")
    return "poles" if name == "theta_phi" else "duff_plane"
