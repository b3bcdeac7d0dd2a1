"""Frame-free Mueller matrices: the 12 × 12 form of the paper's §7.4 (docs/mueller.md).

A Mueller matrix ``M`` maps Stokes vectors written in an INCIDENT frame F_i to Stokes vectors
written in an OUTGOING frame F_o. Both frames follow docs/conventions.md: ``(..., 3, 3)``,
columns x, y, z, right-handed, z the direction in which the light PROPAGATES. For the light
arriving at a surface that is −ω_i in BSDF terms (ω_i points from the surface to the light).

With A(F) the ``(12, 4)`` matrix of S2L2 (paper Eq. 13, ``r = A(F) s``; it is
``nesp_s2l2.s2l2.to_s2l2`` applied to the unit Stokes vectors, so the PSH coefficient
convention lives in one place), S2L2Inv is its transpose (Eq. 14) and

    M̃ = A(F_o) · M · A(F_i)ᵀ        to_s2l2_mueller(M, F_i, F_o)   (frame-free form)
    M  = A(F_o)ᵀ · M̃ · A(F_i)       from_s2l2_mueller(M̃, F_i, F_o) (back; AᵀA = I₄)

(names, argument order and shapes are the public contract of docs/interfaces.md: the
incident frame first, as the light goes).

M̃ does not change when either frame turns about its z (with M changed to match), acts on
S2L2 vectors as M̃ · S2L2(s) = S2L2(M s), and under a global rotation R of both directions
becomes Q(R) M̃ Q(R)ᵀ with the orthogonal ``(12, 12)`` Q(R) of :func:`rotation_action`.

The usual Mueller matrices (:func:`rotator`, :func:`linear_polarizer`, :func:`linear_retarder`,
:func:`fresnel_reflection`, :func:`fresnel_transmission`) are written in this module's frame
convention, stated in each docstring; s3 follows Mitsuba's sign (``mueller.linear_retarder``).

Everything is batched, differentiable, float32/float64, numpy in → numpy out.
"""

from __future__ import annotations

import torch

from nesp_s2l2._checks import (
    array_function,
    broadcast_batch,
    check_finite,
    check_frame,
    check_trailing,
)
from nesp_s2l2.frames import duff_frame, frame_from_columns
from nesp_s2l2.s2l2 import NUM_S2L2, from_s2l2, to_s2l2

__all__ = [
    "s2l2_matrix",
    "to_s2l2_mueller",
    "from_s2l2_mueller",
    "apply_frame_free",
    "apply_compact",
    "rotation_action",
    "rotator",
    "linear_polarizer",
    "linear_retarder",
    "fresnel_coefficients",
    "fresnel_reflection",
    "fresnel_transmission",
    "interface_frames",
]


def _check_mueller(name: str, m: torch.Tensor, size: int, validate: bool) -> None:
    check_trailing(name, m, (size, size), f"(..., {size}, {size})")
    if validate:
        check_finite(name, m)


@array_function
def s2l2_matrix(frame: torch.Tensor, *, validate: bool = True) -> torch.Tensor:
    """A(F): the ``(..., 12, 4)`` matrix with S2L2(s; F) = A(F) s (paper Eq. 13).

    Its transpose is S2L2Inv at F (Eq. 14), and A(F)ᵀ A(F) = I₄ for every frame.

    Args:
        frame: ``(..., 3, 3)`` frames (columns x, y, z; z = propagation).
        validate: check the frames' values (orthonormal, right-handed, finite).

    Returns:
        ``(..., 12, 4)``; column j is the S2L2 vector of the unit Stokes vector e_j.
    """
    check_frame("frame", frame, validate)
    eye = torch.eye(4, dtype=frame.dtype, device=frame.device)
    # (..., 1, 3, 3) against (4, 4): row j of the result is to_s2l2(e_j; F).
    rows = to_s2l2(eye, frame.unsqueeze(-3), validate=False)
    return rows.transpose(-1, -2)


@array_function
def to_s2l2_mueller(
    mueller: torch.Tensor,
    frame_in: torch.Tensor,
    frame_out: torch.Tensor,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """M̃ = A(F_o) M A(F_i)ᵀ, the frame-free ``(..., 12, 12)`` form of Mueller matrices.

    Args:
        mueller: ``(..., 4, 4)`` Mueller matrices from Stokes vectors in ``frame_in`` to
            Stokes vectors in ``frame_out``.
        frame_in: ``(..., 3, 3)`` incident frames (z: the incident light's direction of
            travel, −ω_i in BSDF terms).
        frame_out: ``(..., 3, 3)`` outgoing frames (z: the outgoing light's direction of
            travel). Batch shapes of all three broadcast.
        validate: check values (finite matrices, orthonormal right-handed frames).

    Returns:
        ``(..., 12, 12)``; rows index the outgoing S2L2 vector, columns the incident one.
    """
    _check_mueller("mueller", mueller, 4, validate)
    broadcast_batch(
        {"mueller": (mueller, 2), "frame_out": (frame_out, 2), "frame_in": (frame_in, 2)}
    )
    check_frame("frame_out", frame_out, validate)
    check_frame("frame_in", frame_in, validate)
    a_out = s2l2_matrix(frame_out, validate=False)
    a_in = s2l2_matrix(frame_in, validate=False)
    return a_out @ mueller @ a_in.transpose(-1, -2)


@array_function
def from_s2l2_mueller(
    mueller_ff: torch.Tensor,
    frame_in: torch.Tensor,
    frame_out: torch.Tensor,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """M = A(F_o)ᵀ M̃ A(F_i): read a frame-free matrix out in any pair of frames.

    Exact inverse of :func:`to_s2l2_mueller` when the frames' z are the directions M̃ was
    built at; elsewhere (an interpolated M̃) it is the orthogonal projection onto the
    Mueller matrices between those two directions.

    Args:
        mueller_ff: ``(..., 12, 12)`` frame-free matrices.
        frame_in, frame_out: ``(..., 3, 3)`` frames to express the result in.

    Returns:
        ``(..., 4, 4)`` Mueller matrices from ``frame_in`` Stokes to ``frame_out`` Stokes.
    """
    _check_mueller("mueller_ff", mueller_ff, NUM_S2L2, validate)
    broadcast_batch(
        {"mueller_ff": (mueller_ff, 2), "frame_out": (frame_out, 2), "frame_in": (frame_in, 2)}
    )
    check_frame("frame_out", frame_out, validate)
    check_frame("frame_in", frame_in, validate)
    a_out = s2l2_matrix(frame_out, validate=False)
    a_in = s2l2_matrix(frame_in, validate=False)
    return a_out.transpose(-1, -2) @ mueller_ff @ a_in


@array_function
def apply_frame_free(
    mueller_ff: torch.Tensor, r: torch.Tensor, *, validate: bool = True
) -> torch.Tensor:
    """M̃ r: a frame-free Mueller matrix acting on S2L2 vectors.

    For r = S2L2(s; F_i) this is S2L2(M s; F_o). Any other 12-vector is projected first:
    M̃ r = S2L2(M · S2L2Inv(r; F_i); F_o).

    Args:
        mueller_ff: ``(..., 12, 12)``. r: ``(..., 12)``; batch shapes broadcast.

    Returns:
        ``(..., 12)`` outgoing S2L2 vectors.
    """
    _check_mueller("mueller_ff", mueller_ff, NUM_S2L2, validate)
    check_trailing("r", r, (NUM_S2L2,), "(..., 12)")
    broadcast_batch({"mueller_ff": (mueller_ff, 2), "r": (r, 1)})
    if validate:
        check_finite("r", r)
    return (mueller_ff @ r.unsqueeze(-1)).squeeze(-1)


@array_function
def apply_compact(
    mueller: torch.Tensor,
    frame_in: torch.Tensor,
    frame_out: torch.Tensor,
    r: torch.Tensor,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """M̃ r without forming M̃: S2L2(M · S2L2Inv(r; F_i); F_o).

    The compact storage of a frame-free matrix is the 4 × 4 M in frames that the table's
    directions define (16 numbers a direction pair, no frame stored); this applies it.
    Equal to ``apply_frame_free(to_s2l2_mueller(M, F_i, F_o), r)``.

    Args:
        mueller: ``(..., 4, 4)``; frame_in, frame_out: ``(..., 3, 3)``; r: ``(..., 12)``.

    Returns:
        ``(..., 12)``.
    """
    _check_mueller("mueller", mueller, 4, validate)
    check_trailing("r", r, (NUM_S2L2,), "(..., 12)")
    stokes_in = from_s2l2(r, frame_in, validate=validate)
    stokes_out = (mueller @ stokes_in.unsqueeze(-1)).squeeze(-1)
    return to_s2l2(stokes_out, frame_out, validate=False)


def _probe_frames(dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """Six fixed frames whose A(F) together span the 12-dim S2L2 space (well conditioned)."""
    eye = torch.eye(3, dtype=dtype, device=device)
    x, y, z = eye
    cols = [(x, y, z), (y, z, x), (z, x, y), (-x, y, -z), (-y, z, -x), (-z, x, -y)]
    return torch.stack([torch.stack(c, dim=-1) for c in cols])


@array_function
def rotation_action(rotation: torch.Tensor) -> torch.Tensor:
    """Q(R): the orthogonal ``(..., 12, 12)`` with A(R F) = Q(R) A(F) for every frame F.

    A global rotation of all directions (frames F ↦ R F, Stokes numbers unchanged) maps
    S2L2 vectors r ↦ Q r and frame-free Mueller matrices M̃ ↦ Q M̃ Qᵀ. Q is block diagonal:
    1 on s0 and s3, the real form of the Wigner D² matrix on r1..r10.

    Args:
        rotation: ``(..., 3, 3)`` rotation matrices (checked orthonormal, det +1).

    Returns:
        ``(..., 12, 12)``, solved exactly from six probe frames (least squares on a
        consistent, full-rank system: residual at rounding level).
    """
    check_frame("rotation", rotation, True)
    probes = _probe_frames(rotation.dtype, rotation.device)  # (6, 3, 3)
    a = s2l2_matrix(probes, validate=False)  # (6, 12, 4)
    rotated = s2l2_matrix(rotation.unsqueeze(-3) @ probes, validate=False)  # (..., 6, 12, 4)
    a_all = torch.cat(a.unbind(0), dim=-1)  # (12, 24)
    b_all = torch.cat(rotated.unbind(-3), dim=-1)  # (..., 12, 24)
    # Q a_all = b_all, with a_all a_allᵀ invertible: Q = b_all a_allᵀ (a_all a_allᵀ)⁻¹.
    gram = a_all @ a_all.transpose(-1, -2)
    return torch.linalg.solve(gram, (b_all @ a_all.transpose(-1, -2)).transpose(-1, -2)).transpose(
        -1, -2
    )


# ----------------------------------------------------------------------------- the usual ones


def _as_angle(angle: torch.Tensor | float, like: torch.Tensor | None = None) -> torch.Tensor:
    if isinstance(angle, torch.Tensor):
        return angle if angle.is_floating_point() else angle.double()
    dtype = like.dtype if like is not None else torch.float64
    return torch.tensor(float(angle), dtype=dtype)


def _stack4(rows: list[list[torch.Tensor]]) -> torch.Tensor:
    flat = torch.broadcast_tensors(*[v for row in rows for v in row])
    return torch.stack(flat, dim=-1).reshape(*flat[0].shape, 4, 4)


@array_function
def rotator(angle: torch.Tensor | float) -> torch.Tensor:
    """C(ψ): Stokes vectors in F to Stokes vectors in G = F·Rz(ψ) (docs/conventions.md).

    s1' = cos2ψ s1 + sin2ψ s2, s2' = −sin2ψ s1 + cos2ψ s2 (Mitsuba's ``mueller.rotator``).

    Args:
        angle: ``(...)`` ψ in radians. Returns: ``(..., 4, 4)``.
    """
    psi = _as_angle(angle)
    c, s = torch.cos(2 * psi), torch.sin(2 * psi)
    one, zero = torch.ones_like(c), torch.zeros_like(c)
    return _stack4(
        [[one, zero, zero, zero], [zero, c, s, zero], [zero, -s, c, zero], [zero, zero, zero, one]]
    )


def _rotated_element(angle: torch.Tensor, element: torch.Tensor) -> torch.Tensor:
    """An element whose axis lies at ``angle`` from x towards y: C(−θ) M₀ C(θ)."""
    return rotator(-angle) @ element @ rotator(angle)


@array_function
def linear_polarizer(angle: torch.Tensor | float = 0.0) -> torch.Tensor:
    """Ideal linear polarizer, transmission axis at ``angle`` from the frame's x towards y.

    Args:
        angle: ``(...)`` radians (same frame for input and output: the light goes straight on).

    Returns:
        ``(..., 4, 4)``; at angle 0: ½ [[1,1,0,0],[1,1,0,0],[0,0,0,0],[0,0,0,0]].
    """
    theta = _as_angle(angle)
    half, zero = torch.full_like(theta, 0.5), torch.zeros_like(theta)
    base = _stack4(
        [
            [half, half, zero, zero],
            [half, half, zero, zero],
            [zero, zero, zero, zero],
            [zero, zero, zero, zero],
        ]
    )
    return _rotated_element(theta, base)


@array_function
def linear_retarder(angle: torch.Tensor | float, phase: torch.Tensor | float) -> torch.Tensor:
    """Linear retarder: fast axis at ``angle`` from x towards y, retardance ``phase``.

    At angle 0 it is Mitsuba's ``mueller.linear_retarder(phase)``:
    s2' = cos δ s2 + sin δ s3, s3' = −sin δ s2 + cos δ s3: Jones diag(1, e^{iδ}) with
    C + iD = conj(J₁₁) J₂₂, the rule the Fresnel matrices follow.

    Args:
        angle, phase: ``(...)`` radians, broadcast together. Returns: ``(..., 4, 4)``.
    """
    theta = _as_angle(angle)
    delta = _as_angle(phase, theta)
    theta, delta = torch.broadcast_tensors(theta, delta)
    c, s = torch.cos(delta), torch.sin(delta)
    one, zero = torch.ones_like(c), torch.zeros_like(c)
    base = _stack4(
        [[one, zero, zero, zero], [zero, one, zero, zero], [zero, zero, c, s], [zero, zero, -s, c]]
    )
    return _rotated_element(theta, base)


def _complex_eta(eta: torch.Tensor | complex | float, like: torch.Tensor) -> torch.Tensor:
    complex_dtype = torch.complex128 if like.dtype == torch.float64 else torch.complex64
    if isinstance(eta, torch.Tensor):
        return eta.to(complex_dtype)
    return torch.tensor(complex(eta), dtype=complex_dtype)


def fresnel_coefficients(
    cos_theta_i: torch.Tensor, eta: torch.Tensor | complex | float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Fresnel amplitude coefficients in this module's s/p frames (:func:`interface_frames`).

    With η = n₂/n₁ (complex for a conductor: n + ik), cos θ_t = sqrt(1 − (1 − cos²θ_i)/η²):

        r_s = (cos θ_i − η cos θ_t)/(cos θ_i + η cos θ_t),
        r_p = (η cos θ_i − cos θ_t)/(η cos θ_i + cos θ_t),
        t_s = 2 cos θ_i/(cos θ_i + η cos θ_t),  t_p = 2 cos θ_i/(η cos θ_i + cos θ_t).

    In frames with x = s (perpendicular to the plane of incidence) and y = z × x on both
    sides, the reflected field's components are r_s E_s and r_p E_p: at normal incidence
    r_p = −r_s because y flips with z, at grazing incidence both tend to −1.

    Args:
        cos_theta_i: ``(...)`` cosine of the angle of incidence, in [0, 1].
        eta: relative index of refraction, scalar or ``(...)``, real or complex.

    Returns:
        (r_s, r_p, t_s, t_p, cos_theta_t), complex tensors of the broadcast shape.
    """
    e = _complex_eta(eta, cos_theta_i)
    ci = cos_theta_i.to(e.dtype)
    ct = torch.sqrt(1 - (1 - ci * ci) / (e * e))
    # The transmitted wave decays into the medium: Im(η cos θ_t) ≥ 0 picks the sqrt branch.
    ct = torch.where((e * ct).imag < 0, -ct, ct)
    r_s = (ci - e * ct) / (ci + e * ct)
    r_p = (e * ci - ct) / (e * ci + ct)
    t_s = 2 * ci / (ci + e * ct)
    t_p = 2 * ci / (e * ci + ct)
    return r_s, r_p, t_s, t_p, ct


def _diagonal_jones_mueller(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Mueller matrix of the Jones matrix diag(a, b), s3 with Mitsuba's sign."""
    aa, bb = (a * a.conj()).real, (b * b.conj()).real
    ab = a * b.conj()
    p, m = 0.5 * (aa + bb), 0.5 * (aa - bb)
    c, d = ab.real, ab.imag
    zero = torch.zeros_like(p)
    return _stack4(
        [[p, m, zero, zero], [m, p, zero, zero], [zero, zero, c, d], [zero, zero, -d, c]]
    )


@array_function
def fresnel_reflection(
    cos_theta_i: torch.Tensor, eta: torch.Tensor | complex | float
) -> torch.Tensor:
    """Mueller matrix of specular reflection, in the s/p frames of :func:`interface_frames`.

    [[A, B, 0, 0], [B, A, 0, 0], [0, 0, C, D], [0, 0, −D, C]] with A ± B = |r_s|², |r_p|²
    and C + iD = conj(r_s) r_p (:func:`fresnel_coefficients`). For a dielectric (real η,
    total internal reflection included) and a conductor (complex η = n + ik).

    s3 sign: :func:`fresnel_coefficients` uses the e^{−iωt} convention (η = n + ik); the
    conjugate amplitudes are those of Mitsuba's e^{+iωt} convention (η = n − ik, see
    ``fresnel_polarized`` in mitsuba/render/fresnel.h), and with them this is Mitsuba's
    ``mueller.specular_reflection`` exactly: its s/p basis (x = n × d_in) is this module's
    x turned by 180°, which leaves Stokes vectors unchanged. Checked against Mitsuba for
    dielectrics, total internal reflection and conductors in
    tests/data_gen/test_datagen_mueller.py. At normal incidence it is |r|² diag(1, 1, −1, −1).

    Args:
        cos_theta_i: ``(...)`` in [0, 1]. eta: scalar or ``(...)``, real or complex.

    Returns:
        ``(..., 4, 4)`` real, dtype of ``cos_theta_i``.
    """
    validate_cos(cos_theta_i)
    r_s, r_p, _, _, _ = fresnel_coefficients(cos_theta_i, eta)
    # Conjugate amplitudes: s3 with Mitsuba's sign (the module's stated convention).
    return _diagonal_jones_mueller(r_s.conj(), r_p.conj()).to(cos_theta_i.dtype)


@array_function
def fresnel_transmission(cos_theta_i: torch.Tensor, eta: float | torch.Tensor) -> torch.Tensor:
    """Mueller matrix of specular transmission into a dielectric (real η), s/p frames.

    The amplitude coefficients t_s, t_p times the irradiance factor η cos θ_t / cos θ_i, so
    that reflection and transmission add up to 1 for unpolarized light (s0 row: R + T = 1).
    Radiance picks up a further (n_t/n_i)² = η² across the interface (L/n² is conserved;
    not included here; Mitsuba's ``dielectric`` applies it in radiance mode as η_ti²). Zero
    beyond the critical angle. Equal to Mitsuba's ``mueller.specular_transmission`` (same s/p
    basis up to a 180° turn of x); the amplitudes are conjugated like in
    :func:`fresnel_reflection` (a no-op for real t_s, t_p).

    Args:
        cos_theta_i: ``(...)`` in [0, 1]; eta: real, scalar or ``(...)``.

    Returns:
        ``(..., 4, 4)``.
    """
    validate_cos(cos_theta_i)
    _, _, t_s, t_p, ct = fresnel_coefficients(cos_theta_i, eta)
    e = _complex_eta(eta, cos_theta_i)
    ci = cos_theta_i.to(e.dtype)
    # No transmitted power under total internal reflection, nor at grazing incidence.
    none = (ct.imag.abs() > 0) | (ci.real <= 0)
    factor = torch.where(none, torch.zeros_like(ct), e * ct / torch.where(none, 1, ci)).real
    jones = _diagonal_jones_mueller(t_s.conj(), t_p.conj())
    return (factor.unsqueeze(-1).unsqueeze(-1) * jones).to(cos_theta_i.dtype)


def validate_cos(cos_theta_i: torch.Tensor) -> bool:
    """Raise ValueError unless ``cos_theta_i`` is finite and within [0, 1]."""
    if not isinstance(cos_theta_i, torch.Tensor) or not cos_theta_i.is_floating_point():
        raise ValueError("cos_theta_i: expected a floating-point array")
    check_finite("cos_theta_i", cos_theta_i)
    bad = (cos_theta_i < 0) | (cos_theta_i > 1)
    if bool(bad.any()):
        value = float(cos_theta_i[bad].flatten()[0])
        raise ValueError(f"cos_theta_i: expected values in [0, 1], got {value:g}")
    return True


@array_function
def interface_frames(
    normal: torch.Tensor, direction_in: torch.Tensor, direction_out: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The s/p frames of :func:`fresnel_reflection` / :func:`fresnel_transmission`.

    x = s = normalize(d_in × n) on both sides (perpendicular to the plane of incidence),
    y = z × x, z = the direction of travel: d_in for the incident frame, d_out for the
    outgoing one. At normal incidence (d_in ∥ n) the plane is undefined and x is taken from
    the Duff frame of d_in.

    Args:
        normal: ``(..., 3)`` surface normals (unit).
        direction_in: ``(..., 3)`` the incident light's direction of travel (unit, towards
            the surface: d_in · n < 0 on the side n points to).
        direction_out: ``(..., 3)`` the reflected or transmitted direction of travel (unit).

    Returns:
        (frame_in, frame_out), ``(..., 3, 3)`` each.
    """
    broadcast_batch(
        {
            "normal": (normal, 1),
            "direction_in": (direction_in, 1),
            "direction_out": (direction_out, 1),
        }
    )
    normal, direction_in, direction_out = torch.broadcast_tensors(
        normal, direction_in, direction_out
    )
    s = torch.linalg.cross(direction_in, normal, dim=-1)
    norm = torch.linalg.vector_norm(s, dim=-1, keepdim=True)
    fallback = duff_frame(direction_in, validate=False)[..., :, 0]
    at_normal = norm <= 1e-12
    s = torch.where(at_normal, fallback, s / torch.where(at_normal, torch.ones_like(norm), norm))
    y_in = torch.linalg.cross(direction_in, s, dim=-1)
    y_out = torch.linalg.cross(direction_out, s, dim=-1)
    return frame_from_columns(s, y_in, direction_in), frame_from_columns(s, y_out, direction_out)
