"""Frame fields on the sphere of directions and the Stokes rotation rule.

Conventions (docs/conventions.md):

- A frame is a ``(..., 3, 3)`` matrix whose COLUMNS are x, y, z; orthonormal, right-handed
  (x × y = z); z is the direction in which light PROPAGATES.
- Stokes vectors are ``(..., 4)`` = (s0, s1, s2, s3) relative to a frame. For
  G = F·Rz(ψ): s1' = cos2ψ s1 + sin2ψ s2, s2' = −sin2ψ s1 + cos2ψ s2 (c' = e^{−2iψ} c with
  c = s1 + i s2) — Mitsuba's ``rotator`` rule.

Every frame field here takes directions ``(..., 3)`` (normalized internally) and returns
``(..., 3, 3)``. All are vectorized, differentiable, and accept numpy or torch.
"""

from __future__ import annotations

import torch

from nesp_s2l2._checks import (
    FRAME_TOL,
    array_function,
    broadcast_batch,
    check_direction,
    check_finite,
    check_frame,
    check_trailing,
)

__all__ = [
    "theta_phi_frame",
    "duff_frame",
    "camera_frame",
    "rotate_stokes",
    "frame_from_columns",
]


def frame_from_columns(x: torch.Tensor, y: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """Stack three ``(..., 3)`` vectors as the columns of a ``(..., 3, 3)`` frame."""
    return torch.stack((x, y, z), dim=-1)


def _normalize(v: torch.Tensor) -> torch.Tensor:
    return v / torch.linalg.vector_norm(v, dim=-1, keepdim=True)


@array_function
def theta_phi_frame(z: torch.Tensor, *, validate: bool = True) -> torch.Tensor:
    """θφ frame field: x = e_θ, y = e_φ, z = w for w = (sinθcosφ, sinθsinφ, cosθ).

    Args:
        z: ``(..., 3)`` propagation directions (normalized internally).
        validate: check values (finite, non-zero); shape is always checked.

    Returns:
        ``(..., 3, 3)`` frames, columns x, y, z. Singular at the poles ±ẑ, where φ = 0 is
        used: x = (±1, 0, 0), y = (0, 1, 0). Gradients stay finite there (safe division).
    """
    check_direction("z", z, validate)
    w = _normalize(z)
    wx, wy, wz = w.unbind(-1)
    rho2 = wx * wx + wy * wy
    at_pole = rho2 <= torch.finfo(w.dtype).tiny ** 0.5
    rho = torch.sqrt(torch.where(at_pole, torch.ones_like(rho2), rho2))
    cos_phi = torch.where(at_pole, torch.ones_like(wx), wx / rho)
    sin_phi = torch.where(at_pole, torch.zeros_like(wy), wy / rho)
    rho = torch.where(at_pole, torch.zeros_like(rho), rho)
    # e_θ = (cosθ cosφ, cosθ sinφ, −sinθ); at the poles cosθ = sign(wz), sinθ = 0.
    cos_theta = torch.where(at_pole, torch.sign(wz), wz)
    x = torch.stack((cos_theta * cos_phi, cos_theta * sin_phi, -rho), dim=-1)
    y = torch.stack((-sin_phi, cos_phi, torch.zeros_like(cos_phi)), dim=-1)
    return frame_from_columns(x, y, w)


@array_function
def duff_frame(z: torch.Tensor, *, validate: bool = True) -> torch.Tensor:
    """Duff et al. 2017 frame (Mitsuba ``coordinate_system(n)``, NeSpoF's frame field).

    sign = +1 if n.z >= 0 else −1; a = −1/(sign + n.z); b = n.x n.y a;
    x = (1 + sign n.x² a, sign b, −sign n.x); y = (b, sign + n.y² a, −n.y).
    It jumps across the world xy-plane n.z = 0.

    Args:
        z: ``(..., 3)`` propagation directions (normalized internally).

    Returns:
        ``(..., 3, 3)`` frames, columns x, y, z.
    """
    check_direction("z", z, validate)
    n = _normalize(z)
    nx, ny, nz = n.unbind(-1)
    sign = torch.where(nz >= 0, torch.ones_like(nz), -torch.ones_like(nz))
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    x = torch.stack((1 + sign * nx * nx * a, sign * b, -sign * nx), dim=-1)
    y = torch.stack((b, sign + ny * ny * a, -ny), dim=-1)
    return frame_from_columns(x, y, n)


@array_function
def camera_frame(d: torch.Tensor, up: torch.Tensor, *, validate: bool = True) -> torch.Tensor:
    """Mitsuba's perspective-camera Stokes frame (what its ``stokes`` integrator writes).

    z = −d (light propagates from the scene into the camera), x = normalize(d × up),
    y = z × x.

    Args:
        d: ``(..., 3)`` camera ray directions, from the camera INTO the scene (normalized
            internally).
        up: ``(..., 3)`` the camera's up vector in world space (camera-to-world applied to
            (0, 1, 0)); broadcasts against ``d``.
        validate: check values; raises where ``d`` is parallel to ``up`` (frame undefined).

    Returns:
        ``(..., 3, 3)`` frames, columns x, y, z.
    """
    check_direction("d", d, validate)
    check_direction("up", up, validate)
    broadcast_batch({"d": (d, 1), "up": (up, 1)})
    d, up = torch.broadcast_tensors(_normalize(d), up)  # linalg.cross needs equal ndim
    cross = torch.linalg.cross(d, up, dim=-1)
    if validate:
        norm = torch.linalg.vector_norm(cross.detach(), dim=-1)
        if bool((norm <= 1e-9).any()):
            raise ValueError("d: ray direction parallel to the camera up vector 'up'")
    x = _normalize(cross)
    z = -d
    y = torch.linalg.cross(z, x, dim=-1)
    return frame_from_columns(x, y, z)


def spin_phase(
    frame_to: torch.Tensor, frame_from: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """(p, q) with p + i q = m_to · conj(m_from), m = (x + i y)/√2, for frames sharing z.

    For frame_to = frame_from · Rz(ψ) this is e^{−iψ}. Returns two ``(...)`` tensors.
    """
    x_to, y_to = frame_to[..., :, 0], frame_to[..., :, 1]
    x_from, y_from = frame_from[..., :, 0], frame_from[..., :, 1]
    p = 0.5 * ((x_to * x_from).sum(-1) + (y_to * y_from).sum(-1))
    q = 0.5 * ((y_to * x_from).sum(-1) - (x_to * y_from).sum(-1))
    return p, q


@array_function
def rotate_stokes(
    stokes: torch.Tensor,
    frame_from: torch.Tensor,
    frame_to: torch.Tensor,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """Re-express Stokes vectors given in ``frame_from`` in ``frame_to`` (same z).

    c_to = c_from · (m_to · conj(m_from))², c = s1 + i s2; s0 and s3 unchanged.

    Args:
        stokes: ``(..., 4)`` Stokes vectors in ``frame_from``.
        frame_from, frame_to: ``(..., 3, 3)`` frames (columns x, y, z) sharing z; the batch
            shapes of all three broadcast (numpy rules, aligned on the right).
        validate: check values: finite, orthonormal right-handed frames, and equal z
            within the frame tolerance of ``nesp_s2l2._checks``.

    Returns:
        ``(..., 4)`` Stokes vectors in ``frame_to``.
    """
    check_trailing("stokes", stokes, (4,), "(..., 4)")
    check_frame("frame_from", frame_from, validate)
    check_frame("frame_to", frame_to, validate)
    broadcast_batch(
        {"stokes": (stokes, 1), "frame_from": (frame_from, 2), "frame_to": (frame_to, 2)}
    )
    if validate:
        check_finite("stokes", stokes)
        dz = (frame_from[..., :, 2] - frame_to[..., :, 2]).detach().abs()
        tol = 10 * FRAME_TOL.get(stokes.dtype, 1e-2)
        if dz.numel() and float(dz.amax()) > tol:
            raise ValueError(
                "frame_to: frames must share the propagation direction z with frame_from "
                f"(max |z_to - z_from| = {float(dz.amax()):.3g} > {tol:g})"
            )
    p, q = spin_phase(frame_to, frame_from)
    cos2 = p * p - q * q
    sin2 = 2 * p * q
    s0, s1, s2, s3 = stokes.unbind(-1)
    r1 = s1 * cos2 - s2 * sin2
    r2 = s1 * sin2 + s2 * cos2
    s0, r1, r2, s3 = torch.broadcast_tensors(s0, r1, r2, s3)
    return torch.stack((s0, r1, r2, s3), dim=-1)
