"""Rendering a sphere with a tabulated pBRDF (docs/mueller.md, "Application 2").

A sphere seen by a small Mitsuba-style perspective camera is lit by an environment; its
Stokes images (in the Mitsuba camera frame of every pixel, as the project's datasets are)
are computed by a deterministic quadrature over environment directions ω_k (an equirect grid
of nodes with their exact solid angles Δω_k), direct illumination only:

    L_out(ω_o) = Σ_k M(ω_k, ω_o) · L(ω_k) Δω_k        (M includes the cosine, as Mitsuba's eval)

The pBRDF lives in the LOCAL shading frame of each surface point (columns t, b, n of a tangent
frame T, chosen per point by ``tangent``); directions and Stokes frames are carried into it by
Tᵀ (a frame F becomes Tᵀ F, the Stokes numbers stay). The incident light's frame has
z = −ω_i (direction of travel), the outgoing one z = ω_o. A *transport* applies one pair's
Mueller matrix and is one of

- :func:`exact_transport`: the exact per-pair Mueller matrix, asked for directly in the
  incident light's frame and the camera frame (the quadrature's own reference);
- :func:`frame_free_transport`: the frame-free M̃ (12 × 12) acting on S2L2 vectors,
  L̃_out = Σ M̃ · S2L2(L_k) Δω_k, read out by S2L2Inv at the camera frame;
- :func:`frame_table_transport`: a table of 4 × 4 entries stored in a frame field (θφ or
  Duff): rotate the Stokes vector into the table's incident frame, apply, rotate out.

Everything is float64 torch (``data_gen.mueller_render.exact_mueller`` wraps Mitsuba's numpy
evaluator, ``data_gen.mueller.mueller_function``). The library never imports Mitsuba:
Mitsuba's reference render is made in ``data_gen.mueller_render`` and handed in as arrays.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.envmap.grids import equirect_directions, frame_field, pixel_solid_angles
from nesp_s2l2.frames import camera_frame, duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.mueller import fresnel_reflection, interface_frames
from nesp_s2l2.s2l2 import from_s2l2, to_s2l2
from nesp_s2l2.sky import rayleigh_sky

__all__ = [
    "SphereView",
    "EnvQuadrature",
    "Transport",
    "MuellerFn",
    "rayleigh_env",
    "exact_transport",
    "frame_free_transport",
    "frame_table_transport",
    "stokes_rotation_matrix",
    "analytic_pbrdf",
    "tangent_frames",
    "render_sphere",
    "render_sphere_table",
    "stokes_psnr",
    "seam_score",
    "compare",
    "markdown_table",
    "figure",
    "targets",
]

#: ``fn(wi, wo, frame_in, frame_out) -> M`` with wi, wo ``(N, 3)`` local unit vectors (normal
#: +z, wi from the surface towards the light), frames ``(N, 3, 3)`` (z = −wi resp. wo) and M
#: ``(N, 4, 4)`` from incident Stokes in frame_in to outgoing Stokes in frame_out.
MuellerFn = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]

#: ``transport(wi, wo, frame_in, frame_out, stokes_in) -> stokes_out``: ``(N, 3)``, ``(N, 3)``,
#: ``(N, 3, 3)``, ``(N, 3, 3)``, ``(N, E, 4)`` → ``(N, E, 4)`` (outgoing Stokes in frame_out;
#: E environments share the pair's Mueller matrix).
Transport = Callable[
    [torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor
]


def _normalize(v: torch.Tensor) -> torch.Tensor:
    return v / torch.linalg.vector_norm(v, dim=-1, keepdim=True)


# --------------------------------------------------------------------------------- geometry


@dataclass(frozen=True)
class SphereView:
    """A sphere seen by a Mitsuba perspective camera (``fov_axis="x"``, box pixel filter).

    Args:
        width, height: image size in pixels.
        fov_deg: horizontal field of view.
        eye, target, up: camera placement (Mitsuba ``look_at``); image columns grow towards
            forward × up, row 0 at the top (as :class:`nesp_s2l2.envmap.PerspectiveCamera`).
        center, radius: the sphere.
        supersample: ``s`` gives s × s stratified ray positions per pixel (pixel-area average,
            what a box filter converges to).
    """

    width: int = 48
    height: int = 48
    fov_deg: float = 32.0
    eye: tuple[float, float, float] = (0.0, -4.0, 1.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 1.0
    supersample: int = 2

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1:
            raise ValueError(f"width, height: must be >= 1, got {self.width}x{self.height}")
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"fov_deg: must lie in (0, 180), got {self.fov_deg}")
        if self.radius <= 0:
            raise ValueError(f"radius: must be > 0, got {self.radius}")
        if self.supersample < 1:
            raise ValueError(f"supersample: must be >= 1, got {self.supersample}")

    def basis(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(forward, right, up) ``(3,)`` float64, right = forward × up (Mitsuba image x)."""
        eye = torch.tensor(self.eye, dtype=torch.float64)
        f = _normalize(torch.tensor(self.target, dtype=torch.float64) - eye)
        right = torch.linalg.cross(f, torch.tensor(self.up, dtype=torch.float64), dim=-1)
        if float(right.norm()) < 1e-9:
            raise ValueError(f"up: parallel to the viewing direction ({self.up})")
        right = _normalize(right)
        return f, right, torch.linalg.cross(right, f, dim=-1)

    def rays(self, offsets: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Ray directions ``(H, W, S, 3)`` and camera frames ``(H, W, S, 3, 3)``.

        Args:
            offsets: ``(S, 2)`` positions inside the pixel in [0, 1]² (x to the right, y
                down); default the s × s stratum centres.
        """
        if offsets is None:
            s = self.supersample
            k = (torch.arange(s, dtype=torch.float64) + 0.5) / s
            offsets = torch.stack(torch.meshgrid(k, k, indexing="xy"), -1).reshape(-1, 2)
        f, right, up = self.basis()
        half_w = math.tan(math.radians(self.fov_deg) / 2)
        half_h = half_w * self.height / self.width
        cols = torch.arange(self.width, dtype=torch.float64)[:, None] + offsets[None, :, 0]
        rows = torch.arange(self.height, dtype=torch.float64)[:, None] + offsets[None, :, 1]
        a = (2 * cols / self.width - 1) * half_w  # (W, S)
        b = (1 - 2 * rows / self.height) * half_h  # (H, S)
        d = f + a[None, :, :, None] * right + b[:, None, :, None] * up
        d = _normalize(d)
        return d, camera_frame(d, up.expand_as(d), validate=False)

    def intersect(self, d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Nearest hits of rays ``d`` ``(..., 3)`` from the eye: (hit mask ``(...)``, points)."""
        o = torch.tensor(self.eye, dtype=torch.float64) - torch.tensor(
            self.center, dtype=torch.float64
        )
        b = (d * o).sum(-1)
        disc = b * b - (o * o).sum() + self.radius**2
        hit = disc > 0
        t = -b - torch.sqrt(disc.clamp(min=0))
        hit = hit & (t > 0)
        p = torch.tensor(self.center, dtype=torch.float64) + o + t[..., None] * d
        return hit, p

    def interior_mask(self) -> torch.Tensor:
        """``(H, W)`` bool: pixels whose whole footprint lies on the sphere (its four corners
        hit; the sphere's image is convex)."""
        corners = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
        d, _ = self.rays(corners.double())
        hit, _ = self.intersect(d)
        return hit.all(-1)


def tangent_frames(normals: torch.Tensor, mode: str | torch.Tensor = "duff") -> torch.Tensor:
    """Per-point tangent frames ``(N, 3, 3)`` (columns t, b, n) for unit normals ``(N, 3)``.

    Args:
        mode: ``"duff"`` (Duff et al.'s frame of n), ``"theta_phi"`` (θφ frame of n), or a
            ``(N,)`` tensor of angles ψ turning the Duff frame about n (any frame works for an
            isotropic pBRDF: the frame-free path must not care).
    """
    if isinstance(mode, torch.Tensor):
        base = duff_frame(normals, validate=False)
        c, s = torch.cos(mode)[:, None], torch.sin(mode)[:, None]
        t = c * base[..., 0] + s * base[..., 1]
        b = -s * base[..., 0] + c * base[..., 1]
        return torch.stack((t, b, base[..., 2]), dim=-1)
    if mode == "duff":
        return duff_frame(normals, validate=False)
    if mode == "theta_phi":
        return theta_phi_frame(normals, validate=False)
    raise ValueError(f"tangent: unknown mode {mode!r}; expected 'duff', 'theta_phi' or angles")


# ------------------------------------------------------------------------------ environment


@dataclass
class EnvQuadrature:
    """Quadrature nodes over the sphere of directions with the environment's radiance there.

    Attributes:
        dirs: ``(K, 3)`` world directions from the scene towards the environment (= ω_i).
        weights: ``(K,)`` solid angles Δω_k (sum 4π).
        frames: ``(K, 3, 3)`` world frames of the arriving light (z = −dirs).
        stokes: ``(K, E, 4)`` radiance Stokes vectors in ``frames`` of E environments.
    """

    dirs: torch.Tensor
    weights: torch.Tensor
    frames: torch.Tensor
    stokes: torch.Tensor

    @classmethod
    def equirect(
        cls,
        res: int,
        envs: list[Callable[[torch.Tensor, torch.Tensor], torch.Tensor]],
        frames: str = "theta_phi",
        rotation: torch.Tensor | None = None,
    ) -> EnvQuadrature:
        """Nodes at the pixel centres of a ``res × 2res`` equirect grid (exact solid angles).

        Args:
            envs: E functions ``env(view_dirs (K, 3), frames (K, 3, 3)) -> (K, 4)`` Stokes.
            frames: world frame field for the incident light (``"theta_phi"``, ``"duff"``,
                ``"cubemap"``); the result must not depend on it.
            rotation: ``(3, 3)`` optional rotation applied to the node grid (frames follow).
        """
        d = equirect_directions(res).reshape(-1, 3)
        w = pixel_solid_angles("equirect", res).reshape(-1)
        if rotation is not None:
            d = d @ torch.as_tensor(rotation, dtype=torch.float64).T
        f = frame_field(frames, -d)
        if not envs:
            raise ValueError("envs: need at least one environment function")
        return cls(d, w, f, torch.stack([env(d, f) for env in envs], dim=1))


def rayleigh_env(
    sun: tuple[float, float, float] = (0.5, 0.2, 0.6),
    dop_max: float = 0.8,
    polarized: bool = True,
    intensity: float = 1.0,
) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
    """The Rayleigh sky of :func:`nesp_s2l2.sky.rayleigh_sky` as an environment function.

    ``polarized=False`` keeps only s0 = I₀(1 + cos²γ) (what a Mitsuba envmap can emit).
    Returns ``env(view_dirs (K, 3), frames (K, 3, 3)) -> (K, 4)``.
    """
    sun_t = torch.tensor(sun, dtype=torch.float64)

    def env(view_dirs: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
        s = rayleigh_sky(view_dirs, frames, sun_t, dop_max, intensity, validate=False)
        if not polarized:
            s = torch.cat((s[..., :1], torch.zeros_like(s[..., 1:])), dim=-1)
        return s

    return env


# ------------------------------------------------------------------------------- transports


def stokes_rotation_matrix(frame_from: torch.Tensor, frame_to: torch.Tensor) -> torch.Tensor:
    """``(..., 4, 4)`` C with C s_from = s_to for frames ``(..., 3, 3)`` sharing z."""
    eye = torch.eye(4, dtype=frame_from.dtype)
    cols = rotate_stokes(
        eye, frame_from[..., None, :, :], frame_to[..., None, :, :], validate=False
    )
    return cols.transpose(-1, -2)


def exact_transport(fn: MuellerFn) -> Transport:
    """Transport by the exact Mueller matrix asked for in the given frames."""

    def transport(wi, wo, frame_in, frame_out, stokes_in):  # type: ignore[no-untyped-def]
        m = fn(wi, wo, frame_in, frame_out)
        return (m[:, None] @ stokes_in[..., None])[..., 0]

    return transport


def frame_free_transport(
    fn_ff: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
) -> Transport:
    """Transport by a frame-free ``fn_ff(wi, wo) -> M̃ (N, 12, 12)`` (local coordinates).

    S2L2 of the incident Stokes vector in its (local) frame, M̃ applied, S2L2Inv at the
    outgoing (camera) frame. Summing the outgoing S2L2 vectors before the readout gives the
    same result (the readout is linear), so this is the paper's L̃_out = Σ M̃ S2L2(L) Δω.
    """

    def transport(wi, wo, frame_in, frame_out, stokes_in):  # type: ignore[no-untyped-def]
        r = to_s2l2(stokes_in, frame_in[:, None], validate=False)
        r_out = (fn_ff(wi, wo)[:, None] @ r[..., None])[..., 0]
        return from_s2l2(r_out, frame_out[:, None], validate=False)

    return transport


def frame_table_transport(
    lookup: Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor, torch.Tensor]],
) -> Transport:
    """Transport by a frame-based table: ``lookup(wi, wo) -> (M, G_in, G_out)`` gives the
    interpolated 4 × 4 entries in the table's own frames; Stokes vectors are rotated from the
    light's frame into G_in, multiplied, and rotated from G_out into the outgoing frame."""

    def transport(wi, wo, frame_in, frame_out, stokes_in):  # type: ignore[no-untyped-def]
        m, g_in, g_out = lookup(wi, wo)
        s = rotate_stokes(stokes_in, frame_in[:, None], g_in[:, None], validate=False)
        s = (m[:, None] @ s[..., None])[..., 0]
        return rotate_stokes(s, g_out[:, None], frame_out[:, None], validate=False)

    return transport


def analytic_pbrdf(
    albedo: float = 0.5, eta: float = 1.5, alpha: float = 0.25, specular: float = 1.0
) -> MuellerFn:
    """A library-only polarizing BRDF: depolarizing Lambert + Fresnel-GGX specular lobe.

    M = cos θ_i [albedo/π · D₀ + specular · F(ω_i·h) D(h) G / (4 cos θ_i cos θ_o)], with D₀ the
    depolarizer, F the Fresnel reflection Mueller matrix in the s/p frames of the microfacet
    h (:func:`nesp_s2l2.mueller.interface_frames`), GGX D and the separable Smith G. Exact in
    any pair of frames (rotated from s/p). Used by the tests; not Mitsuba's pplastic.
    """
    if not 0.0 <= albedo <= 1.0:
        raise ValueError(f"albedo: must lie in [0, 1], got {albedo}")
    if alpha <= 0:
        raise ValueError(f"alpha: must be > 0, got {alpha}")

    def g1(w: torch.Tensor) -> torch.Tensor:
        c2 = w[..., 2].clamp(min=1e-12) ** 2
        return 2 / (1 + torch.sqrt(1 + alpha**2 * (1 - c2) / c2))

    def fn(wi, wo, frame_in, frame_out):  # type: ignore[no-untyped-def]
        ci, co = wi[..., 2], wo[..., 2]
        valid = (ci > 0) & (co > 0)
        h = _normalize(wi + wo)
        ch = h[..., 2].clamp(min=1e-12)
        d = alpha**2 / (math.pi * (ch * ch * (alpha**2 - 1) + 1) ** 2)
        value = specular * d * g1(wi) * g1(wo) / (4 * co.clamp(min=1e-12))
        cos_d = (wi * h).sum(-1).clamp(0, 1)
        f = fresnel_reflection(cos_d, eta)
        sp_in, sp_out = interface_frames(h, -wi, wo)
        f = stokes_rotation_matrix(sp_out, frame_out) @ f @ stokes_rotation_matrix(frame_in, sp_in)
        m = value[..., None, None] * f
        m[..., 0, 0] += albedo / math.pi * ci
        return torch.where(valid[..., None, None], m, torch.zeros_like(m))

    return fn


# ------------------------------------------------------------------------------- the render


def render_sphere(
    view: SphereView,
    quad: EnvQuadrature,
    transport: Transport,
    tangent: str | Callable[[torch.Tensor], torch.Tensor] = "duff",
    chunk_pairs: int = 400_000,
) -> torch.Tensor:
    """Stokes images ``(E, H, W, 4)`` of the sphere (one per environment of ``quad``), camera
    frames, direct light, background 0.

    Each of the s² rays of a pixel is shaded by the quadrature Σ_k M(ω_k, ω_o) L_k Δω_k over
    the nodes above its tangent plane; the pixel is the mean over its rays (misses count 0,
    as Mitsuba with ``hide_emitters``).

    Args:
        tangent: :func:`tangent_frames` mode, or a callable ``normals (N, 3) -> (N, 3, 3)``.
        chunk_pairs: (point, node) pairs evaluated at once.
    """
    hit, idx, n, tt, cam_l = _shading_points(view, tangent)
    d, _ = view.rays()
    wo_l = (tt @ (-d.reshape(-1, 3)[idx])[..., None])[..., 0]
    n_env = quad.stokes.shape[1]
    out = torch.zeros(len(idx), n_env, 4, dtype=torch.float64)
    cos = n @ quad.dirs.T  # (P, K)
    per_chunk = max(1, chunk_pairs // max(1, quad.dirs.shape[0] // 2))
    for start in range(0, len(idx), per_chunk):
        sl = slice(start, start + per_chunk)
        pi, ki = torch.nonzero(cos[sl] > 0, as_tuple=True)
        pg = pi + start
        wi = (tt[pg] @ quad.dirs[ki][..., None])[..., 0]
        f_in = tt[pg] @ quad.frames[ki]
        s_out = transport(wi, wo_l[pg], f_in, cam_l[pg], quad.stokes[ki])
        out.index_add_(0, pg, s_out * quad.weights[ki][:, None, None])
    return _assemble(hit, idx, out)


def _shading_points(
    view: SphereView, tangent: str | Callable[[torch.Tensor], torch.Tensor]
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(hit mask ``(H, W, S)``, flat hit indices ``(P,)``, normals ``(P, 3)``, world→local
    ``(P, 3, 3)``, local camera frames ``(P, 3, 3)``)."""
    d, cam = view.rays()
    hit, p = view.intersect(d)
    idx = torch.nonzero(hit.reshape(-1))[:, 0]
    cam_hit = cam.reshape(-1, 3, 3)[idx]
    n = _normalize(p.reshape(-1, 3)[idx] - torch.tensor(view.center, dtype=torch.float64))
    t = tangent(n) if callable(tangent) else tangent_frames(n, tangent)
    tt = t.transpose(-1, -2)
    return hit, idx, n, tt, tt @ cam_hit


def _assemble(hit: torch.Tensor, idx: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
    """Per-ray results ``(P, E, 4)`` → pixel means ``(E, H, W, 4)`` (misses count 0)."""
    n_env = out.shape[1]
    image = torch.zeros(hit.numel(), n_env, 4, dtype=torch.float64)
    image[idx] = out
    return image.reshape(*hit.shape, n_env, 4).mean(2).permute(2, 0, 1, 3)


def render_sphere_table(
    view: SphereView,
    quad: EnvQuadrature,
    table: Any,
    method: str,
    renormalize: bool = False,
    tangent: str | Callable[[torch.Tensor], torch.Tensor] = "duff",
    points_per_chunk: int = 64,
) -> torch.Tensor:
    """:func:`render_sphere` with a :class:`nesp_s2l2.mueller_table.MuellerTable` (compact
    storage), computed by splatting instead of one lookup per (point, node) pair.

    The table's interpolated matrix is bilinear in the node matrices, with weights w_a(ω_i)
    w_b(ω_o), so Σ_k M(ω_k, ω_o) s_k Δω_k = Σ_b w_b Σ_a M_ab S_a with S_a = Σ_k w_a(ω_k) s_k Δω_k:
    each point splats its incident light onto the table's incident nodes once and applies the
    node matrices once. Equal, up to rounding, to summing ``table.lookup`` per pair:

    - ``"frame"``: s_k rotated into the storage frame field at the query (``query_frames``),
      splatted as Stokes vectors; the result is in the storage frame at ω_o, rotated into the
      camera frame.
    - ``"frame_free"``: r_k = S2L2(s_k) (spin-2 part / λ_i with ``renormalize``) splatted;
      node Stokes A_aᵀ R_a, M_ab, lifted by A_b and summed (spin-2 / λ_o), S2L2Inv at the camera.

    Returns:
        ``(E, H, W, 4)`` Stokes images in the camera frames.
    """
    if method not in ("frame", "frame_free"):
        raise ValueError(f"method: expected 'frame' or 'frame_free', got {method!r}")
    if renormalize and method != "frame_free":
        raise ValueError("renormalize: only defined for method='frame_free'")
    if getattr(table, "mueller", None) is None:
        raise ValueError("table: needs compact storage (table.mueller)")
    hit, idx, n, tt, cam_l = _shading_points(view, tangent)
    d, _ = view.rays()
    wo_all = (tt @ (-d.reshape(-1, 3)[idx])[..., None])[..., 0]
    n_in = table.dir_in.shape[0]
    n_env, width = quad.stokes.shape[1], (4 if method == "frame" else 12)
    out = torch.zeros(len(idx), n_env, 4, dtype=torch.float64)
    cos = n @ quad.dirs.T
    for start in range(0, len(idx), points_per_chunk):
        sl = slice(start, start + points_per_chunk)
        n_pts = tt[sl].shape[0]
        pi, ki = torch.nonzero(cos[sl] > 0, as_tuple=True)
        wi = (tt[sl][pi] @ quad.dirs[ki][..., None])[..., 0]
        wo = wo_all[sl]
        f_in = tt[sl][pi] @ quad.frames[ki]
        s = quad.stokes[ki] * quad.weights[ki][:, None, None]  # (N, E, 4)
        idx_i, w_i = table.grid_in.interpolation(wi)
        if method == "frame":
            g_in = table.query_frames(wi, wo[pi])[0]
            v = rotate_stokes(s, f_in[:, None], g_in[:, None], validate=False)
        else:
            v = to_s2l2(s, f_in[:, None], validate=False)
            if renormalize:
                lam = torch.linalg.vector_norm(
                    (w_i[..., None] * table.dir_in[idx_i]).sum(1), dim=-1
                ).clamp_min(1e-300)
                v = torch.cat((v[..., :1], v[..., 1:11] / lam[:, None, None], v[..., 11:]), -1)
        splat = torch.zeros(n_pts * n_in, n_env, width, dtype=torch.float64)
        for a in range(4):
            splat.index_add_(0, pi * n_in + idx_i[:, a], w_i[:, a, None, None] * v)
        splat = splat.reshape(n_pts, n_in, n_env, width)
        if method == "frame_free":
            splat = torch.einsum("akj,paek->paej", table.a_in, splat)  # node Stokes
        idx_o, w_o = table.grid_out.interpolation(wo)  # (P, 4)
        res = torch.zeros(n_pts, n_env, width, dtype=torch.float64)
        for b in range(4):
            m = table.mueller[:, idx_o[:, b]].transpose(0, 1)  # (P, n_in, 4, 4)
            t_b = torch.einsum("pajk,paek->pej", m, splat)
            if method == "frame_free":
                t_b = torch.einsum("pkj,pej->pek", table.a_out[idx_o[:, b]], t_b)
            res += w_o[:, b, None, None] * t_b
        if method == "frame":
            g_out = table.query_frames(wo, wo)[1]
            res = rotate_stokes(res, g_out[:, None], cam_l[sl][:, None], validate=False)
        else:
            if renormalize:
                lam = torch.linalg.vector_norm(
                    (w_o[..., None] * table.dir_out[idx_o]).sum(1), dim=-1
                ).clamp_min(1e-300)
                res = torch.cat(
                    (res[..., :1], res[..., 1:11] / lam[:, None, None], res[..., 11:]), -1
                )
            res = from_s2l2(res, cam_l[sl][:, None], validate=False)
        out[sl] = res
    return _assemble(hit, idx, out)


# ---------------------------------------------------------------------------------- metrics


def _as_np(x: Any) -> np.ndarray:
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


def stokes_psnr(
    image: Any, reference: Any, mask: Any, peak: float | None = None
) -> dict[str, float]:
    """PSNR (dB) of s0, s1, s2 and of all three together over ``mask``.

    Args:
        image, reference: ``(H, W, 4)`` Stokes images (same frames).
        mask: ``(H, W)`` bool pixels to score.
        peak: signal peak; default the reference's largest s0 in the mask (one peak for all
            components, so s1/s2 errors are on the scale of the intensity).
    """
    x, y, m = _as_np(image), _as_np(reference), _as_np(mask).astype(bool)
    if x.shape != y.shape or x.shape[:2] != m.shape:
        raise ValueError(f"image {x.shape}, reference {y.shape}, mask {m.shape}: mismatch")
    peak = float(y[m][:, 0].max()) if peak is None else float(peak)
    err = (x[m] - y[m])[:, :3]
    out = {}
    for name, e in (("s0", err[:, 0]), ("s1", err[:, 1]), ("s2", err[:, 2]), ("all", err)):
        mse = float(np.mean(np.square(e)))
        out[name] = float("inf") if mse == 0 else 10 * math.log10(peak * peak / mse)
    return out


def _jumps(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Linear-polarization jumps |Δ(s1, s2)| between 4-neighbours inside ``mask``: ``(P,)``."""
    lin = image[..., 1:3]
    parts = []
    for axis in (0, 1):
        a = np.take(lin, range(lin.shape[axis] - 1), axis=axis)
        b = np.take(lin, range(1, lin.shape[axis]), axis=axis)
        ma = np.take(mask, range(mask.shape[axis] - 1), axis=axis)
        mb = np.take(mask, range(1, mask.shape[axis]), axis=axis)
        parts.append(np.linalg.norm(a - b, axis=-1)[ma & mb])
    return np.concatenate(parts)


def seam_score(image: Any, reference: Any, mask: Any) -> float:
    """Largest neighbour jump of (s1, s2) in ``image`` relative to the reference's own jump at
    the same pixel pair, floored by the reference's median jump:

        max_pairs |Δ(s1, s2)|_image / (|Δ(s1, s2)|_reference + median_pairs |Δ(s1, s2)|_reference)

    A seam-free image that follows the reference scores below about 1 (the reference itself
    scores < 1); a jump several times the reference's own differences (a frame seam) scores
    well above. Noise in the image raises the score, so a second Mitsuba seed measures the
    floor.
    """
    x, y, m = _as_np(image), _as_np(reference), _as_np(mask).astype(bool)
    jx, jy = _jumps(x, m), _jumps(y, m)
    floor = float(np.median(jy))
    if floor <= 0:
        raise ValueError("reference: no linear polarization to measure seams against")
    return float(np.max(jx / (jy + floor)))


def compare(
    images: dict[str, Any], reference: str, mask: Any, seam_reference: str | None = None
) -> dict[str, dict[str, float]]:
    """PSNR (:func:`stokes_psnr`) and seam score of every image against ``images[reference]``
    (seams against ``images[seam_reference]``, default the same)."""
    if reference not in images:
        raise ValueError(f"reference: {reference!r} not among {sorted(images)}")
    seam_ref = images[seam_reference or reference]
    out = {}
    for name, img in images.items():
        row = {f"psnr_{k}": v for k, v in stokes_psnr(img, images[reference], mask).items()}
        row["seam"] = seam_score(img, seam_ref, mask)
        out[name] = row
    return out


def markdown_table(title: str, rows: dict[str, dict[str, float]], note: str = "") -> str:
    """A markdown table of :func:`compare` rows."""
    keys = ["psnr_s0", "psnr_s1", "psnr_s2", "psnr_all", "seam"]
    lines = [f"### {title}", "", note, "", "| method | " + " | ".join(keys) + " |"]
    lines.append("|" + "---|" * (len(keys) + 1))
    for name, row in rows.items():
        cells = [f"{row[k]:.2f}" if math.isfinite(row[k]) else "inf" for k in keys]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


@dataclass
class StudyConfig:
    """Settings of the study (all recorded in the results JSON)."""

    view: SphereView = field(default_factory=SphereView)
    env_res: int = 48
    sun: tuple[float, float, float] = (0.5, 0.2, 0.6)
    dop_max: float = 0.8

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def targets(
    unpolarized: dict[str, dict[str, float]],
    unpolarized_vs_exact: dict[str, dict[str, float]],
    polarized: dict[str, dict[str, float]],
) -> dict[str, dict[str, Any]]:
    """Which methods meet the study's targets (rows of :func:`compare`).

    - unpolarized sky, against Mitsuba seed 1: PSNR of s0, s1, s2 and all at least Mitsuba
      seed 2's (the deviation is within Mitsuba's own noise), seam score at most seed 2's;
    - polarized sky, against the exact quadrature: the same bounds taken from Mitsuba seed 2
      against the exact quadrature of the unpolarized sky (the noise floor carried over).
    """
    floor_u = unpolarized["mitsuba_seed2"]
    floor_x = unpolarized_vs_exact["mitsuba_seed2"]
    comps = ("psnr_s0", "psnr_s1", "psnr_s2", "psnr_all")
    out: dict[str, dict[str, Any]] = {}
    for name in polarized:
        u, p = unpolarized[name], polarized[name]
        out[name] = {
            "unpolarized_within_noise": all(u[c] >= floor_u[c] for c in comps),
            "unpolarized_seam_free": u["seam"] <= floor_u["seam"],
            "polarized_within_noise": all(p[c] >= floor_x[c] for c in comps),
            "polarized_seam_free": p["seam"] <= floor_x["seam"],
        }
    return out


def timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    """(fn(), seconds)."""
    start = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - start


def save_arrays(path: str | Path, arrays: dict[str, Any]) -> None:
    """``np.savez_compressed`` of float32 arrays, atomically."""
    from nesp_s2l2.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **{k: _as_np(v).astype(np.float32) for k, v in arrays.items()})


FIGURE_ROWS = (
    ("mitsuba", "Mitsuba"),
    ("exact", "exact pairs"),
    ("frame_free", "frame-free table"),
    ("table_theta_phi", "θφ-frame table"),
    ("table_duff", "Duff-frame table"),
    ("table_theta_phi_tilted", "θφ table, tilted storage"),
    ("table_duff_tilted", "Duff table, tilted storage"),
)


def figure(
    path: str | Path,
    unpolarized: dict[str, Any],
    polarized: dict[str, Any],
    mask: Any,
    reference: str = "exact",
) -> None:
    """Rows Mitsuba, exact, frame-free, θφ table, Duff table; for each environment the
    columns s0, s1, s2 (diverging, one scale per environment) and |Δ(s0, s1, s2)| against
    ``reference`` (one scale per environment: the largest table error). Written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from nesp_s2l2.io.atomic import save_figure_atomic

    m = _as_np(mask).astype(bool)
    blocks = (("unpolarized sky", unpolarized), ("polarized Rayleigh sky", polarized))
    fig, axes = plt.subplots(len(FIGURE_ROWS), 8, figsize=(13, 12))
    for col0, (title, images) in zip((0, 4), blocks, strict=True):
        ref = _as_np(images[reference])
        s0_max = float(ref[..., 0].max())
        lin_max = float(np.abs(ref[..., 1:3]).max()) or 1.0
        errs = {
            k: np.linalg.norm(_as_np(v)[..., :3] - ref[..., :3], axis=-1) * m
            for k, v in images.items()
        }
        err_max = (
            max(float(errs[k][m].max()) for k in errs if k.startswith(("table", "frame"))) or 1.0
        )
        for row, (key, label) in enumerate(FIGURE_ROWS):
            ax_row = axes[row, col0 : col0 + 4]
            if key not in images:
                for ax in ax_row:
                    ax.axis("off")
                ax_row[0].text(
                    0.5,
                    0.5,
                    "(Mitsuba cannot emit\npolarized light)",
                    ha="center",
                    va="center",
                    fontsize=8,
                    transform=ax_row[0].transAxes,
                )
                continue
            img = _as_np(images[key])
            ax_row[0].imshow(img[..., 0], cmap="gray", vmin=0, vmax=s0_max)
            for j in (1, 2):
                ax_row[j].imshow(img[..., j], cmap="RdBu_r", vmin=-lin_max, vmax=lin_max)
            ax_row[3].imshow(errs[key], cmap="magma", vmin=0, vmax=err_max)
            for ax in ax_row:
                ax.set_xticks([])
                ax.set_yticks([])
            if col0 == 0:
                ax_row[0].set_ylabel(label, fontsize=9)
            if row == 0 or (col0 == 4 and row == 1):
                for ax, name in zip(ax_row, ("s0", "s1", "s2", f"|Δ| vs {reference}"), strict=True):
                    ax.set_title(f"{title}\n{name}" if name == "s0" else name, fontsize=9)
        axes[-1, col0 + 3].set_xlabel(f"error scale 0…{err_max:.3g}", fontsize=8)
        axes[-1, col0 + 1].set_xlabel(f"s1, s2 scale ±{lin_max:.3g}", fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)
