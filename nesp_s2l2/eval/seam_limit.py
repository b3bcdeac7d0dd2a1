"""The seam at its limit: a head's error on rays an infinitesimal step either side of the Duff
plane, where no continuous Duff-frame head can be right on both sides.

Why. The pixel metrics J and Jex (:mod:`nesp_s2l2.eval.metrics`) compare the step across the
pixel pair that straddles the world xy-plane with the steps next to it. A Duff head that has
learnt to bend its output across the plane within about a pixel is scored seam-free by them,
and one that smears the flip over a few pixels hides it among its neighbours' steps. Neither
can escape this metric:

A Duff-frame head outputs Stokes f(d) in the Duff frame of the world propagation direction
z = −d, a continuous function of d (an MLP of the encoded direction), composited along the
ray and rotated into the camera frame. The Duff frame jumps across z_z = 0: the two branches
B₊, B₋ (z_z ≥ 0 and z_z < 0 in the Duff formula) differ there by a turn about z. Rays at
z_z = ±ε (ε → 0) carry, in the limit, the same light G₀ (the ground truth is continuous) and
the same head output f, so the camera-frame predictions are R₊f and R₋f (R± the rotation from
B± to the camera frame) and

    |R₊f − G₀|² + |R₋f − G₀|² = |f − R₊ᵀG₀|² + |f − R₋ᵀG₀|²  ≥  ½ |(R₊ᵀ − R₋ᵀ) G₀|²

whatever f is, however long the head trains and whatever its encoding. The ground truth, any
continuous camera-frame prediction (S2L2's, a frame-free field's) and a Duff head whose frame
field does not flip there have no such floor: their limit error is their ordinary error.

What is measured, per view, for every 4-neighbour pixel pair (a, b) whose propagation
directions straddle the plane (z_z changes sign; both pixels' s1 and s2 observed in every
channel):

- the crossing: the point at parameter t ∈ (0, 1) between the two pixel centres where the
  pinhole ray direction's world z vanishes (the un-normalized direction is linear in the pixel
  position, so t is exact for an undistorted camera);
- two probe rays at t − δ and t + δ (δ = :data:`PROBE_OFFSET` of the pair's spacing), one on
  each side of the plane, rendered by the head;
- the reference G₀ = (1 − t) G_a + t G_b, the ground truth at the crossing.

Metrics (``(s1, s2)`` only; RMS per component like ``band_rmse``):

- ``seam_limit_rmse``: RMS of P − G₀ over both probes of every pair and every channel;
- ``seam_limit_floor``: the smallest ``seam_limit_rmse`` that ANY continuous Duff-frame head can
  reach on these views, sqrt(mean |(R₊ᵀ − R₋ᵀ)G₀|² / 8) — a property of the ground truth and the
  Duff frame alone, the same for every head;
- ``seam_limit_excess`` Lex = (``seam_limit_rmse`` − ``outside_rmse``) ÷ the ground truth's RMS
  per component at the crossings, sqrt(mean(s1² + s2²) / 2): how much worse than its own error
  away from the plane the head is at the plane, in units of the light's polarization there;
- ``seam_limit_jump``: mean |P₊ − P₋| ÷ sqrt(mean(s1² + s2²)) of G₀ — the jump of the
  prediction across the plane itself (0 for any continuous prediction; a Duff head can make it
  0 only by passing through zero polarization there, which ``seam_limit_rmse`` then counts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.types import View
from nesp_s2l2.frames import camera_frame, duff_frame, rotate_stokes

__all__ = ["PROBE_OFFSET", "SeamProbes", "seam_probes", "SeamLimitAccumulator"]

# The probes' offset from the crossing, as a share of the pixel pair's spacing: small enough
# that the head's output is the same on both sides to float precision (a change of direction
# of ~1e-5 rad at a 64-pixel, 40° view), large enough that float32 keeps the sign of z_z.
PROBE_OFFSET = 1e-3


@dataclass
class SeamProbes:
    """The probe rays of one view's straddling pixel pairs (K pairs, 2K rays: the ray on the
    side z_z < 0 of pair k at index 2k, the ray on the side z_z ≥ 0 at 2k + 1).

    Attributes:
        origins, directions: ``(2K, 3)`` world rays (unit directions d, into the scene).
        camera_frames: ``(2K, 3, 3)`` Mitsuba camera frames of the probe rays.
        reference: ``(2K, C, 4)`` the ground truth at the crossing, G₀, in each probe's camera
            frame (the same light for both probes of a pair).
    """

    origins: torch.Tensor
    directions: torch.Tensor
    camera_frames: torch.Tensor
    reference: torch.Tensor

    def __len__(self) -> int:
        return int(self.origins.shape[0])


def seam_probes(view: View, offset: float = PROBE_OFFSET) -> SeamProbes | None:
    """The probe rays of ``view`` (its ``stokes`` ``(H, W, C, 4)`` and ``mask`` give G₀ and the
    usable pairs); None when no usable pixel pair straddles the Duff plane."""
    if not 0.0 < offset < 0.5:
        raise ValueError(f"offset: must be in (0, 0.5) of a pixel spacing, got {offset}")
    if view.stokes is None:
        raise ValueError(f"view {view.name!r} has no ground-truth image to probe the seam with")
    h, w = view.height, view.width
    rays = view_rays(view, torch.float64)
    d = rays.directions.reshape(h, w, 3)
    gt = torch.as_tensor(view.stokes, dtype=torch.float64)
    if view.mask is None:
        ok = torch.ones(h, w, dtype=torch.bool)
    else:
        m = torch.as_tensor(view.mask)
        ok = (m[..., 1] & m[..., 2]).all(-1)
    c2w = torch.as_tensor(view.c2w, dtype=torch.float64)
    back = c2w[:3, 2]  # OpenGL camera z: towards the viewer
    up = c2w[:3, 1]
    # pinhole directions scaled to unit depth: linear in the pixel position
    u = d / (-(d @ back)).clamp_min(1e-12)[..., None]
    pairs_u, pairs_g = [], []
    for dim in (0, 1):
        n = (h, w)[dim]
        if n < 2:
            continue
        ua, ub = u.narrow(dim, 0, n - 1), u.narrow(dim, 1, n - 1)
        ga, gb = gt.narrow(dim, 0, n - 1), gt.narrow(dim, 1, n - 1)
        both = ok.narrow(dim, 0, n - 1) & ok.narrow(dim, 1, n - 1)
        # propagation z = −d: the pair straddles where d_z changes sign
        straddle = ((ua[..., 2] > 0) != (ub[..., 2] > 0)) & both
        if not bool(straddle.any()):
            continue
        ua, ub, ga, gb = ua[straddle], ub[straddle], ga[straddle], gb[straddle]
        pairs_u.append((ua, ub))
        pairs_g.append((ga, gb))
    if not pairs_u:
        return None
    ua = torch.cat([p[0] for p in pairs_u])
    ub = torch.cat([p[1] for p in pairs_u])
    ga = torch.cat([p[0] for p in pairs_g])
    gb = torch.cat([p[1] for p in pairs_g])
    t = ua[:, 2] / (ua[:, 2] - ub[:, 2])  # (K,) crossing, in (0, 1]
    dirs = []
    for side in (-1.0, 1.0):
        s = t + side * offset
        p = torch.lerp(ua, ub, s[:, None])
        dirs.append(p / torch.linalg.vector_norm(p, dim=-1, keepdim=True))
    # order the two probes of each pair so that index 2k lies on the side z_z < 0 (d_z > 0)
    lower_first = dirs[0][:, 2] > 0
    d_lo = torch.where(lower_first[:, None], dirs[0], dirs[1])
    d_hi = torch.where(lower_first[:, None], dirs[1], dirs[0])
    keep = (d_lo[:, 2] > 0) & (d_hi[:, 2] <= 0)  # both probes on their side in float64
    d_lo, d_hi, t, ga, gb = d_lo[keep], d_hi[keep], t[keep], ga[keep], gb[keep]
    if not len(t):
        return None
    g0 = torch.lerp(ga, gb, t[:, None, None])  # (K, C, 4)
    directions = torch.stack((d_lo, d_hi), dim=1).reshape(-1, 3)  # (2K, 3)
    frames = camera_frame(directions, up.expand_as(directions), validate=False)
    reference = g0.repeat_interleave(2, dim=0)
    origins = c2w[:3, 3].expand_as(directions)
    f32 = torch.float32
    return SeamProbes(
        origins.to(f32).contiguous(),
        directions.to(f32).contiguous(),
        frames.to(f32).contiguous(),
        reference.to(f32).contiguous(),
    )


def duff_branch_gap(probes: SeamProbes) -> torch.Tensor:
    """``(K, C)`` |(R₊ᵀ − R₋ᵀ)G₀|² per pair and channel (s1, s2): the squared difference
    between the ground truth at the crossing expressed in the two Duff branches' frames."""
    z = -probes.directions.double()
    frames = probes.camera_frames.double()
    ref = probes.reference.double()
    duff = duff_frame(z, validate=False)  # each probe in its own side's branch
    in_duff = rotate_stokes(ref, frames.unsqueeze(-3), duff.unsqueeze(-3), validate=False)
    lo, hi = in_duff[0::2], in_duff[1::2]
    return ((hi[..., 1:3] - lo[..., 1:3]) ** 2).sum(-1)


class SeamLimitAccumulator:
    """Pools :class:`SeamProbes` predictions over views into the module's metrics."""

    def __init__(self) -> None:
        self.err_sq = 0.0  # Σ over probes and channels of |P − G₀|² (s1, s2)
        self.entries = 0  # probes × channels
        self.gt_sq = 0.0  # Σ over probes and channels of |G₀|² (s1, s2)
        self.gap_sq = 0.0  # Σ over pairs and channels of |(R₊ᵀ − R₋ᵀ)G₀|²
        self.jump_sum = 0.0  # Σ over pairs of the channel-mean |P₊ − P₋|
        self.pairs = 0
        self.pair_entries = 0  # pairs × channels

    def add(self, probes: SeamProbes, pred: torch.Tensor) -> None:
        """``pred`` ``(2K, C, 4)``: the head's camera-frame Stokes on the probe rays."""
        ref = probes.reference.double()
        if tuple(pred.shape) != tuple(ref.shape):
            raise ValueError(
                f"pred: expected the probes' shape {tuple(ref.shape)}, got {tuple(pred.shape)}"
            )
        pred = pred.detach().double().cpu()
        err = pred[..., 1:3] - ref[..., 1:3]
        self.err_sq += float((err**2).sum())
        self.gt_sq += float((ref[..., 1:3] ** 2).sum())
        self.entries += ref.shape[0] * ref.shape[1]
        gap = duff_branch_gap(probes)
        self.gap_sq += float(gap.sum())
        self.pair_entries += gap.numel()
        jump = (pred[1::2, :, 1:3] - pred[0::2, :, 1:3]).norm(dim=-1).mean(-1)  # (K,)
        self.jump_sum += float(jump.sum())
        self.pairs += int(jump.shape[0])

    def result(self, outside_rmse: float | None) -> dict:
        """The module's metrics (None where no pair straddled the plane in any view)."""
        if not self.pairs:
            return {
                "seam_limit_rmse": None,
                "seam_limit_floor": None,
                "seam_limit_excess": None,
                "seam_limit_jump": None,
                "seam_limit_pairs": 0,
            }
        rmse = math.sqrt(self.err_sq / (2 * self.entries))
        gt_rms = math.sqrt(self.gt_sq / (2 * self.entries))  # per component
        floor = math.sqrt(self.gap_sq / (8 * self.pair_entries))
        excess = None
        if gt_rms > 0 and outside_rmse is not None:
            excess = (rmse - outside_rmse) / gt_rms
        jump = (self.jump_sum / self.pairs) / (gt_rms * math.sqrt(2)) if gt_rms > 0 else None
        return {
            "seam_limit_rmse": rmse,
            "seam_limit_floor": floor,
            "seam_limit_excess": excess,
            "seam_limit_jump": jump,
            "seam_limit_pairs": self.pairs,
        }
