"""Tabulated pBRDFs: Mueller matrices on a grid of direction pairs, three ways to interpolate.

A :class:`MuellerTable` holds M(ω_i, ω_o) at the node pairs of two :class:`DirectionGrid`\\ s
(θφ node grids about the table's z axis, the surface normal). Directions are in the table's
LOCAL coordinates (normal +z, BSDF convention: ω_i points from the surface to the light,
ω_o from the surface to the viewer). The frames the Mueller matrices are written in follow
docs/conventions.md (``(..., 3, 3)``, columns x, y, z, z = direction of PROPAGATION):

- incident frame F_i: z = −ω_i (the incident light's direction of travel);
- outgoing frame F_o: z = ω_o.

Frames passed in and returned are local too. The table's STORAGE frame field
(``"theta_phi"`` or ``"duff"``) is evaluated on the WORLD directions ``to_world @ ω``: the θφ
field is singular at the world poles ±ẑ, the Duff field across the world xy-plane, so a
tilted normal moves these singular sets into the hemisphere (the study of
:mod:`nesp_s2l2.experiments.mueller_interp`). A local frame is ``to_worldᵀ @ F_world``.

Three lookups, all with the same bilinear weights in (θ, φ) of ω_i and of ω_o (16 node pairs):

- ``method="frame"``: interpolate the 4 × 4 entries as stored (in the storage frame field at
  the nodes) and declare the result to be in the storage frame field at the query — the usual
  practice, wrong wherever the frame field turns fast between nodes;
- ``method="frame_free"``: interpolate M̃ = A(F_o) M A(F_i)ᵀ (:func:`nesp_s2l2.mueller.
  to_s2l2_mueller`) and read it out with :func:`nesp_s2l2.mueller.from_s2l2_mueller` in the
  requested frames; the result does not depend on the storage frame field;
- ``method="frame_free", renormalize=True``: the same with the spin-2 rows of M̃ divided by
  λ_o = |Σ_b w_b ω_o,b| and its spin-2 columns by λ_i = |Σ_a w_a ω_i,a| (the paper's
  renormalized interpolation, Eq. 24, on both sides).

Pole nodes of the θφ storage field: a node ON a world pole (a θ = 0 or θ = π node of a table
whose normal is world ±ẑ) stores M in the limit of the θφ frame along the node's OWN table
meridian φ_node (x = (cos ψ, sin ψ, 0), y = (−sin ψ, cos ψ, 0) at the north pole, with ψ the
world azimuth of that meridian), so that the n_φ pole nodes of one row carry the n_φ meridian
limits and the θφ-frame interpolation stays smooth in (θ, φ) for an untilted table. Any other
node uses the frame field at its direction (which at an exact pole is the φ = 0 frame of
:func:`nesp_s2l2.frames.theta_phi_frame`).

Storage: ``"compact"`` keeps the 16 numbers of M per pair (plus A(F) per node, 48 numbers a
node) and folds the node-to-query transport into 4 × 4 matrices at lookup; ``"full"`` keeps
the 144 numbers of M̃ per pair. Both give the same results to rounding.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from nesp_s2l2._checks import FRAME_TOL, check_frame
from nesp_s2l2.frames import duff_frame, theta_phi_frame
from nesp_s2l2.mueller import fresnel_reflection, interface_frames, s2l2_matrix

__all__ = [
    "FRAME_FIELDS",
    "METHODS",
    "STORAGES",
    "MuellerFunction",
    "DirectionGrid",
    "MuellerTable",
    "field_frames",
    "transport",
    "analytic_pbrdf",
]

FRAME_FIELDS = ("theta_phi", "duff")
METHODS = ("frame", "frame_free")
STORAGES = ("compact", "full")
TWO_PI = 2 * math.pi

#: fn(wi (N, 3), wo (N, 3), frame_in (N, 3, 3), frame_out (N, 3, 3)) → M (N, 4, 4), local
#: coordinates, float64 torch tensors in (numpy or torch accepted back).
MuellerFunction = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], Any]


def _as_float64(name: str, value: Any) -> torch.Tensor:
    t = torch.as_tensor(np.asarray(value) if not isinstance(value, torch.Tensor) else value)
    if not (t.is_floating_point() or t.dtype in (torch.int32, torch.int64)):
        raise ValueError(f"{name}: expected a real array, got dtype {t.dtype}")
    t = t.to(torch.float64)
    if not bool(torch.isfinite(t).all()):
        raise ValueError(f"{name}: contains non-finite values")
    return t


def _unit(name: str, d: torch.Tensor) -> torch.Tensor:
    if d.dim() < 1 or d.shape[-1] != 3:
        raise ValueError(f"{name}: expected shape (..., 3), got {tuple(d.shape)}")
    norm = torch.linalg.vector_norm(d, dim=-1, keepdim=True)
    if d.numel() and float(norm.amin()) <= 1e-12:
        raise ValueError(f"{name}: contains a zero-length direction")
    return d / norm


def _to_world(value: Any) -> torch.Tensor:
    """The local → world rotation as float64 ``(3, 3)`` (None: identity), checked."""
    if value is None:
        return torch.eye(3, dtype=torch.float64)
    to_world = _as_float64("to_world", value)
    if tuple(to_world.shape) != (3, 3):
        raise ValueError(f"to_world: expected a (3, 3) rotation, got shape {tuple(to_world.shape)}")
    err = float((to_world.T @ to_world - torch.eye(3, dtype=to_world.dtype)).abs().amax())
    if err > 1e-9 or float(torch.linalg.det(to_world)) <= 0:
        raise ValueError(
            f"to_world: expected a rotation matrix (orthonormal, det +1); |RᵀR − I| = {err:.3g}, "
            f"det = {float(torch.linalg.det(to_world)):.3g}"
        )
    return to_world


def field_frames(directions: torch.Tensor, frame_field: str) -> torch.Tensor:
    """The storage frame field at WORLD directions: ``(..., 3)`` → ``(..., 3, 3)``."""
    if frame_field == "theta_phi":
        return theta_phi_frame(directions, validate=False)
    if frame_field == "duff":
        return duff_frame(directions, validate=False)
    raise ValueError(f"frame_field: expected one of {FRAME_FIELDS}, got {frame_field!r}")


def transport(frame_from: torch.Tensor, frame_to: torch.Tensor) -> torch.Tensor:
    """T = A(F_to)ᵀ A(F_from): the ``(..., 4, 4)`` Stokes re-expression between frames.

    For frames sharing z it is the Stokes rotation rule (s_to = T s_from, docs/conventions.md);
    for different z it is the orthogonal projection through S2L2 (spin-2 part shrunk by the
    Gram factor Re (m_to · conj(m_from))²).
    """
    return s2l2_matrix(frame_to, validate=False).transpose(-1, -2) @ s2l2_matrix(
        frame_from, validate=False
    )


def _theta_phi(d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(θ, φ) of unit directions, θ by atan2 (accurate near the poles), φ in [0, 2π)."""
    rho = torch.linalg.vector_norm(d[..., :2], dim=-1)
    theta = torch.atan2(rho, d[..., 2])
    phi = torch.remainder(torch.atan2(d[..., 1], d[..., 0]), TWO_PI)
    phi = torch.where(phi >= TWO_PI, phi - TWO_PI, phi)
    return theta, phi


class DirectionGrid:
    """θφ node grid about the table's z axis (the normal), ``n_θ × n_φ`` nodes.

    Args:
        theta: ``(n_θ,)`` strictly increasing polar angles in [0, π] (include θ = 0 when the
            grid covers the pole: all nodes of that row are the same direction).
        phi: ``(n_φ,)`` strictly increasing azimuths in [0, 2π), periodic.

    Bilinear weights: θ clamps at the grid's first and last rows, φ wraps around. A grid
    with one θ or one φ node is constant along that coordinate (``DirectionGrid.single``).
    """

    def __init__(self, theta: Any, phi: Any) -> None:
        theta_t = _as_float64("theta", theta).reshape(-1)
        phi_t = _as_float64("phi", phi).reshape(-1)
        if theta_t.numel() < 1 or phi_t.numel() < 1:
            raise ValueError(
                f"theta, phi: need at least one node each, got {theta_t.numel()}, {phi_t.numel()}"
            )
        if float(theta_t.amin()) < 0 or float(theta_t.amax()) > math.pi:
            raise ValueError(
                f"theta: expected values in [0, π], got [{float(theta_t.amin()):.6g}, "
                f"{float(theta_t.amax()):.6g}]"
            )
        if float(phi_t.amin()) < 0 or float(phi_t.amax()) >= TWO_PI:
            raise ValueError(
                f"phi: expected values in [0, 2π), got [{float(phi_t.amin()):.6g}, "
                f"{float(phi_t.amax()):.6g}]"
            )
        for name, t in (("theta", theta_t), ("phi", phi_t)):
            if t.numel() > 1 and bool((t[1:] <= t[:-1]).any()):
                raise ValueError(f"{name}: nodes must be strictly increasing")
        self.theta = theta_t
        self.phi = phi_t

    @classmethod
    def hemisphere(cls, n_theta: int, n_phi: int, theta_max: float = math.pi / 2) -> DirectionGrid:
        """Equirect grid: θ = linspace(0, θ_max, n_θ) (pole and horizon rows included),
        φ_k = 2πk / n_φ."""
        if n_theta < 2 or n_phi < 1:
            raise ValueError(
                f"n_theta, n_phi: need n_theta >= 2, n_phi >= 1, got {n_theta}, {n_phi}"
            )
        if not 0 < theta_max <= math.pi:
            raise ValueError(f"theta_max: expected a value in (0, π], got {theta_max!r}")
        theta = torch.linspace(0.0, theta_max, n_theta, dtype=torch.float64)
        phi = TWO_PI * torch.arange(n_phi, dtype=torch.float64) / n_phi
        return cls(theta, phi)

    @classmethod
    def single(cls, direction: Any) -> DirectionGrid:
        """One node at ``direction`` ``(3,)`` (a fixed ω_i): every query gets weight 1 on it."""
        d = _unit("direction", _as_float64("direction", direction).reshape(-1))
        theta, phi = _theta_phi(d)
        return cls(theta.reshape(1), phi.reshape(1))

    @property
    def shape(self) -> tuple[int, int]:
        """(n_θ, n_φ)."""
        return (self.theta.numel(), self.phi.numel())

    @property
    def size(self) -> int:
        """Number of nodes n_θ · n_φ (flattened index i_θ · n_φ + i_φ)."""
        return self.theta.numel() * self.phi.numel()

    def directions(self) -> torch.Tensor:
        """``(n_θ, n_φ, 3)`` unit node directions (sinθ cosφ, sinθ sinφ, cosθ)."""
        t, p = torch.meshgrid(self.theta, self.phi, indexing="ij")
        return torch.stack(
            (torch.sin(t) * torch.cos(p), torch.sin(t) * torch.sin(p), torch.cos(t)), dim=-1
        )

    def meridian_tangents(self) -> torch.Tensor:
        """``(n_θ, n_φ, 3)``: (cos φ, sin φ, 0), the in-plane direction of each node's meridian
        (the way a meridian leaves the pole; used for the θφ pole-node limit)."""
        t, p = torch.meshgrid(self.theta, self.phi, indexing="ij")
        return torch.stack((torch.cos(p), torch.sin(p), torch.zeros_like(t)), dim=-1)

    def _axis(
        self, nodes: torch.Tensor, q: torch.Tensor, periodic: bool
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        n = nodes.numel()
        if n == 1:
            zero = torch.zeros_like(q, dtype=torch.long)
            return zero, zero, torch.zeros_like(q)
        if periodic:
            lo = torch.searchsorted(nodes, q.contiguous(), right=True) - 1
            lo = torch.where(lo < 0, torch.full_like(lo, n - 1), lo)
            hi = torch.remainder(lo + 1, n)
            start = nodes[lo]
            width = torch.remainder(nodes[hi] - start, TWO_PI)
            width = torch.where(width <= 0, torch.full_like(width, TWO_PI), width)
            frac = torch.remainder(q - start, TWO_PI) / width
            return lo, hi, frac.clamp(0.0, 1.0)
        qc = q.clamp(float(nodes[0]), float(nodes[-1]))
        lo = (torch.searchsorted(nodes, qc.contiguous(), right=True) - 1).clamp(0, n - 2)
        hi = lo + 1
        frac = ((qc - nodes[lo]) / (nodes[hi] - nodes[lo])).clamp(0.0, 1.0)
        return lo, hi, frac

    def interpolation(self, directions: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """Bilinear (θ, φ) node indices and weights of query directions.

        Args:
            directions: ``(..., 3)`` local query directions (normalized internally).

        Returns:
            (indices ``(..., 4)`` long, flattened i_θ · n_φ + i_φ; weights ``(..., 4)`` float64,
            summing to 1), in the order (θ_lo, φ_lo), (θ_lo, φ_hi), (θ_hi, φ_lo), (θ_hi, φ_hi).
        """
        d = _unit("directions", _as_float64("directions", directions))
        theta, phi = _theta_phi(d)
        t0, t1, ft = self._axis(self.theta, theta, periodic=False)
        p0, p1, fp = self._axis(self.phi, phi, periodic=True)
        n_phi = self.phi.numel()
        idx = torch.stack((t0 * n_phi + p0, t0 * n_phi + p1, t1 * n_phi + p0, t1 * n_phi + p1), -1)
        w = torch.stack(((1 - ft) * (1 - fp), (1 - ft) * fp, ft * (1 - fp), ft * fp), dim=-1)
        return idx, w

    def __repr__(self) -> str:
        return f"DirectionGrid(n_theta={self.shape[0]}, n_phi={self.shape[1]})"


def _node_frames(
    grid: DirectionGrid, sign: float, to_world: torch.Tensor, frame_field: str
) -> tuple[torch.Tensor, torch.Tensor]:
    """Local propagation directions ``(n, 3)`` and storage frames ``(n, 3, 3)`` of the nodes.

    ``sign`` = −1 for the incident side (z = −ω_i), +1 for the outgoing side (z = ω_o).
    """
    z_local = sign * grid.directions().reshape(-1, 3)
    z_world = z_local @ to_world.T
    frames_world = field_frames(z_world, frame_field)
    if frame_field == "theta_phi":
        # Nodes on a world pole, in the table's pole rows: the limit along their own meridian.
        t = grid.theta.repeat_interleave(grid.phi.numel())
        pole_row = (t == 0) | (t == math.pi)
        rho = torch.linalg.vector_norm(z_world[:, :2], dim=-1)
        on_pole = pole_row & (rho <= 1e-12)
        if bool(on_pole.any()):
            tangent = (sign * grid.meridian_tangents().reshape(-1, 3)) @ to_world.T
            psi = torch.atan2(tangent[:, 1], tangent[:, 0])
            c, s = torch.cos(psi), torch.sin(psi)
            north = z_world[:, 2] > 0
            hemi = torch.where(north, torch.ones_like(c), -torch.ones_like(c))
            zero = torch.zeros_like(c)
            x = torch.stack((hemi * c, hemi * s, zero), dim=-1)
            y = torch.stack((-s, c, zero), dim=-1)
            z = torch.stack((zero, zero, hemi), dim=-1)
            limit = torch.stack((x, y, z), dim=-1)
            frames_world = torch.where(on_pole[:, None, None], limit, frames_world)
    return z_local, to_world.T @ frames_world


class MuellerTable:
    """Mueller matrices M(ω_i, ω_o) on ``grid_in × grid_out`` node pairs (module docstring).

    Build with :meth:`from_function`. Attributes (float64, local coordinates):

    - ``dir_in`` ``(n_in, 3)``: −ω_i of the incident nodes; ``dir_out`` ``(n_out, 3)``: ω_o;
    - ``frames_in`` ``(n_in, 3, 3)``, ``frames_out`` ``(n_out, 3, 3)``: storage frames;
    - ``mueller`` ``(n_in, n_out, 4, 4)`` (compact) or ``mueller_ff`` ``(n_in, n_out, 12, 12)``
      (full): the data per pair.
    """

    def __init__(
        self,
        grid_in: DirectionGrid,
        grid_out: DirectionGrid,
        mueller: torch.Tensor,
        frame_field: str,
        to_world: torch.Tensor | None = None,
        storage: str = "compact",
    ) -> None:
        if frame_field not in FRAME_FIELDS:
            raise ValueError(f"frame_field: expected one of {FRAME_FIELDS}, got {frame_field!r}")
        if storage not in STORAGES:
            raise ValueError(f"storage: expected one of {STORAGES}, got {storage!r}")
        rot = _to_world(to_world)
        mueller = _as_float64("mueller", mueller)
        expected = (grid_in.size, grid_out.size, 4, 4)
        if tuple(mueller.shape) != expected:
            raise ValueError(f"mueller: expected shape {expected}, got {tuple(mueller.shape)}")
        self.grid_in, self.grid_out = grid_in, grid_out
        self.frame_field, self.storage, self.to_world = frame_field, storage, rot
        self.dir_in, self.frames_in = _node_frames(grid_in, -1.0, rot, frame_field)
        self.dir_out, self.frames_out = _node_frames(grid_out, 1.0, rot, frame_field)
        self.a_in = s2l2_matrix(self.frames_in, validate=False)  # (n_in, 12, 4)
        self.a_out = s2l2_matrix(self.frames_out, validate=False)  # (n_out, 12, 4)
        self.mueller: torch.Tensor | None = None
        self.mueller_ff: torch.Tensor | None = None
        if storage == "compact":
            self.mueller = mueller.contiguous()
        else:
            self.mueller_ff = (
                self.a_out[None] @ mueller @ self.a_in[:, None].transpose(-1, -2)
            ).contiguous()

    @classmethod
    def from_function(
        cls,
        fn: MuellerFunction,
        grid_in: DirectionGrid,
        grid_out: DirectionGrid,
        frame_field: str,
        to_world: Any = None,
        storage: str = "compact",
        chunk: int = 1 << 16,
    ) -> MuellerTable:
        """Tabulate ``fn`` at every node pair, in the storage frame field's frames.

        Args:
            fn: fn(wi ``(N, 3)``, wo ``(N, 3)``, frame_in ``(N, 3, 3)``, frame_out ``(N, 3, 3)``)
                → M ``(N, 4, 4)`` (numpy or torch), all local, frame_in z = −wi, frame_out
                z = wo. Called with float64 torch tensors, ``chunk`` pairs at a time.
            grid_in, grid_out: node grids of ω_i and ω_o.
            frame_field: ``"theta_phi"`` or ``"duff"``, evaluated on world directions.
            to_world: ``(3, 3)`` rotation, local → world (default identity).
            storage: ``"compact"`` or ``"full"``.
        """
        if frame_field not in FRAME_FIELDS:
            raise ValueError(f"frame_field: expected one of {FRAME_FIELDS}, got {frame_field!r}")
        rot = _to_world(to_world)
        dir_in, f_in = _node_frames(grid_in, -1.0, rot, frame_field)
        dir_out, f_out = _node_frames(grid_out, 1.0, rot, frame_field)
        n_in, n_out = dir_in.shape[0], dir_out.shape[0]
        ii = torch.arange(n_in).repeat_interleave(n_out)
        oo = torch.arange(n_out).repeat(n_in)
        parts = []
        for start in range(0, n_in * n_out, chunk):
            i, o = ii[start : start + chunk], oo[start : start + chunk]
            m = torch.as_tensor(np.asarray(fn(-dir_in[i], dir_out[o], f_in[i], f_out[o])))
            if tuple(m.shape) != (i.numel(), 4, 4):
                raise ValueError(f"fn: expected a ({i.numel()}, 4, 4) result, got {tuple(m.shape)}")
            parts.append(m.to(torch.float64))
        mueller = torch.cat(parts).reshape(n_in, n_out, 4, 4)
        return cls(grid_in, grid_out, mueller, frame_field, rot, storage)

    # ------------------------------------------------------------------ storage accounting

    @property
    def nbytes(self) -> int:
        """Bytes of the stored data: per-pair matrices plus per-node frames and A(F)."""
        per_pair = self.mueller if self.mueller is not None else self.mueller_ff
        assert per_pair is not None
        nodes = [self.frames_in, self.frames_out, self.dir_in, self.dir_out]
        if self.storage == "compact":
            nodes += [self.a_in, self.a_out]
        return per_pair.element_size() * per_pair.numel() + sum(
            t.element_size() * t.numel() for t in nodes
        )

    def numbers_per_pair(self) -> int:
        """16 (compact) or 144 (full)."""
        return 16 if self.storage == "compact" else 144

    # ------------------------------------------------------------------ lookup

    def query_frames(self, wi: torch.Tensor, wo: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The storage frame field at query directions, local: (frame_in, frame_out)."""
        r = self.to_world
        f_in = r.T @ field_frames((-wi) @ r.T, self.frame_field)
        f_out = r.T @ field_frames(wo @ r.T, self.frame_field)
        return f_in, f_out

    def _node_mueller(self, i: torch.Tensor, o: torch.Tensor) -> torch.Tensor:
        if self.mueller is not None:
            return self.mueller[i, o]
        assert self.mueller_ff is not None
        return self.a_out[o].transpose(-1, -2) @ self.mueller_ff[i, o] @ self.a_in[i]

    def lookup(
        self,
        wi: Any,
        wo: Any,
        method: str = "frame_free",
        frame_in: Any = None,
        frame_out: Any = None,
        renormalize: bool = False,
        chunk: int = 1 << 15,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Interpolated Mueller matrices at query pairs.

        Args:
            wi, wo: ``(N, 3)`` local query directions (normalized internally; ω_i towards the
                light, ω_o towards the viewer).
            method: ``"frame"`` (interpolate the stored 4 × 4 entries) or ``"frame_free"``.
            frame_in, frame_out: optional ``(N, 3, 3)`` local frames for the result (z = −wi,
                z = wo); default the storage frame field at the query directions.
            renormalize: frame-free only: divide M̃'s spin-2 rows by λ_o and columns by λ_i.
            chunk: queries processed at a time (memory).

        Returns:
            (M ``(N, 4, 4)``, frame_in ``(N, 3, 3)``, frame_out ``(N, 3, 3)``), float64; numpy
            when ``wi`` was numpy.
        """
        if method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
        if renormalize and method != "frame_free":
            raise ValueError("renormalize: only defined for method='frame_free'")
        as_numpy = isinstance(wi, np.ndarray)
        wi_t = _unit("wi", _as_float64("wi", wi))
        wo_t = _unit("wo", _as_float64("wo", wo))
        if wi_t.dim() != 2 or wo_t.shape != wi_t.shape:
            raise ValueError(
                f"wi, wo: expected equal shapes (N, 3), got {tuple(wi_t.shape)}, "
                f"{tuple(wo_t.shape)}"
            )
        q_in, q_out = self.query_frames(wi_t, wo_t)
        g_in = q_in if frame_in is None else self._requested("frame_in", frame_in, -wi_t)
        g_out = q_out if frame_out is None else self._requested("frame_out", frame_out, wo_t)
        out = []
        for s in range(0, wi_t.shape[0], chunk):
            sl = slice(s, s + chunk)
            out.append(
                self._lookup_chunk(
                    wi_t[sl],
                    wo_t[sl],
                    method,
                    q_in[sl] if frame_in is not None else None,
                    q_out[sl] if frame_out is not None else None,
                    g_in[sl],
                    g_out[sl],
                    renormalize,
                )
            )
        m = torch.cat(out) if out else torch.zeros(0, 4, 4, dtype=torch.float64)
        if as_numpy:
            return m.numpy(), g_in.numpy(), g_out.numpy()
        return m, g_in, g_out

    @staticmethod
    def _requested(name: str, frame: Any, z: torch.Tensor) -> torch.Tensor:
        f = _as_float64(name, frame)
        if tuple(f.shape) != (z.shape[0], 3, 3):
            raise ValueError(f"{name}: expected shape ({z.shape[0]}, 3, 3), got {tuple(f.shape)}")
        check_frame(name, f, True)
        dz = float((f[..., :, 2] - z).abs().amax()) if z.numel() else 0.0
        tol = 10 * FRAME_TOL[torch.float64]
        if dz > tol:
            sign = "−wi" if name == "frame_in" else "wo"
            raise ValueError(f"{name}: z must equal {sign} (max deviation {dz:.3g} > {tol:g})")
        return f

    def _lookup_chunk(
        self,
        wi: torch.Tensor,
        wo: torch.Tensor,
        method: str,
        q_in: torch.Tensor | None,
        q_out: torch.Tensor | None,
        g_in: torch.Tensor,
        g_out: torch.Tensor,
        renormalize: bool,
    ) -> torch.Tensor:
        idx_i, w_i = self.grid_in.interpolation(wi)  # (n, 4)
        idx_o, w_o = self.grid_out.interpolation(wo)
        n = wi.shape[0]
        if method == "frame":
            m = torch.zeros(n, 4, 4, dtype=torch.float64)
            for a in range(4):
                for b in range(4):
                    w = (w_i[:, a] * w_o[:, b])[:, None, None]
                    m = m + w * self._node_mueller(idx_i[:, a], idx_o[:, b])
            # Stored entries are declared to be in the storage field at the query (q_*);
            # q_* is None when the requested frames are that field (no re-expression).
            if q_out is not None:
                m = transport(q_out, g_out) @ m
            if q_in is not None:
                m = m @ transport(g_in, q_in)
            return m
        lam_i = lam_o = None
        if renormalize:
            lam_i = torch.linalg.vector_norm(
                (w_i[..., None] * self.dir_in[idx_i]).sum(1), dim=-1
            ).clamp_min(1e-300)
            lam_o = torch.linalg.vector_norm(
                (w_o[..., None] * self.dir_out[idx_o]).sum(1), dim=-1
            ).clamp_min(1e-300)
        a_gin = s2l2_matrix(g_in, validate=False)  # (n, 12, 4)
        a_gout = s2l2_matrix(g_out, validate=False)
        if self.mueller_ff is not None:
            ff = torch.zeros(n, 12, 12, dtype=torch.float64)
            for a in range(4):
                for b in range(4):
                    w = (w_i[:, a] * w_o[:, b])[:, None, None]
                    ff = ff + w * self.mueller_ff[idx_i[:, a], idx_o[:, b]]
            if renormalize:
                assert lam_i is not None and lam_o is not None
                scale_o = torch.ones(n, 12, dtype=torch.float64)
                scale_o[:, 1:11] = 1 / lam_o[:, None]
                scale_i = torch.ones(n, 12, dtype=torch.float64)
                scale_i[:, 1:11] = 1 / lam_i[:, None]
                ff = scale_o[:, :, None] * ff * scale_i[:, None, :]
            return a_gout.transpose(-1, -2) @ ff @ a_gin
        # Compact: Σ_ab w_a w_b T(F_o,b → G_o) M_ab T(G_i → F_i,a), with 4 × 4 transports.
        t_in = [self.a_in[idx_i[:, a]].transpose(-1, -2) @ a_gin for a in range(4)]
        t_out = [a_gout.transpose(-1, -2) @ self.a_out[idx_o[:, b]] for b in range(4)]
        if renormalize:
            assert lam_i is not None and lam_o is not None
            for t in t_in:
                t[:, :, 1:3] /= lam_i[:, None, None]
            for t in t_out:
                t[:, 1:3, :] /= lam_o[:, None, None]
        m = torch.zeros(n, 4, 4, dtype=torch.float64)
        for b in range(4):
            x = torch.zeros(n, 4, 4, dtype=torch.float64)
            for a in range(4):
                x = x + w_i[:, a, None, None] * (self.mueller[idx_i[:, a], idx_o[:, b]] @ t_in[a])
            m = m + w_o[:, b, None, None] * (t_out[b] @ x)
        return m

    def __repr__(self) -> str:
        return (
            f"MuellerTable(in={self.grid_in!r}, out={self.grid_out!r}, "
            f"frame_field={self.frame_field!r}, storage={self.storage!r})"
        )


# ----------------------------------------------------------------------------- analytic pBRDF


def analytic_pbrdf(
    wi: torch.Tensor,
    wo: torch.Tensor,
    frame_in: torch.Tensor,
    frame_out: torch.Tensor,
    *,
    eta: complex | float = 1.5,
    roughness: float = 0.35,
    diffuse: float = 0.2,
) -> torch.Tensor:
    """A smooth analytic pBRDF (local coordinates, normal +z), for tests and the study.

    M = D(h) · T(F_o^sp → F_o) R_F(ω_i · h; η) T(F_i → F_i^sp) + k_d e₀e₀ᵀ: a Fresnel
    reflection (:func:`nesp_s2l2.mueller.fresnel_reflection`) about the half vector
    h = normalize(ω_i + ω_o), in its s/p frames (:func:`nesp_s2l2.mueller.interface_frames`),
    weighted by the smooth lobe D = exp(−(1 − h_z)/α²), plus a depolarizing diffuse term.
    It is a smooth function of the direction pair (the s/p frames are singular at ω_o = ω_i,
    but the reflection there is isotropic), and it is frame-consistent: asked in other frames
    it changes by the Stokes rotation rule.

    Args:
        wi, wo: ``(N, 3)`` unit directions (ω_i towards the light). frame_in, frame_out:
            ``(N, 3, 3)`` with z = −wi, z = wo. eta: relative index (complex: conductor).
        roughness: α > 0. diffuse: k_d ≥ 0.

    Returns:
        ``(N, 4, 4)`` float64.
    """
    if roughness <= 0:
        raise ValueError(f"roughness: expected a positive value, got {roughness!r}")
    if diffuse < 0:
        raise ValueError(f"diffuse: expected a value >= 0, got {diffuse!r}")
    wi, wo = torch.as_tensor(wi, dtype=torch.float64), torch.as_tensor(wo, dtype=torch.float64)
    frame_in = torch.as_tensor(frame_in, dtype=torch.float64)
    frame_out = torch.as_tensor(frame_out, dtype=torch.float64)
    h = wi + wo
    h = h / torch.linalg.vector_norm(h, dim=-1, keepdim=True).clamp_min(1e-300)
    cos_d = (wi * h).sum(-1).clamp(0.0, 1.0)
    sp_in, sp_out = interface_frames(h, -wi, wo)
    fres = fresnel_reflection(cos_d, eta)
    lobe = torch.exp(-(1 - h[..., 2]) / roughness**2)
    spec = transport(sp_out, frame_out) @ fres @ transport(frame_in, sp_in)
    m = lobe[:, None, None] * spec
    m[:, 0, 0] += diffuse
    return m
