"""Every identity of docs/conventions.md as a property test (float64, numpy in/out).

Left inverse, frame independence, norm, the Gram formula (and antipodal orthogonality,
|(m1·m̄2)²| = cos⁴(β/2)), rotation invariance through ONE orthogonal 12×12 D(R) built by least
squares, rotation-invariant distances, fiberwise R- and C-linearity, continuity at the θφ poles
and across the Duff plane, and the exact two-ray interpolation result cos⁴(δ/4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nesp_s2l2.frames import duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.s2l2 import dop, from_s2l2, interpolate, s2l2_distance, to_s2l2
from nesp_s2l2.stokes import degree_of_polarization
from tests.core.core_helpers import (
    FEW,
    PROPERTY,
    angles,
    frame_with_z,
    frames,
    m_vector,
    rotate_rule,
    rotations,
    rx,
    ry,
    rz,
    seeds,
    stokes_vectors,
    unit,
)

TOL = 1e-12


@PROPERTY
@given(s=stokes_vectors, frame=frames)
def test_left_inverse(s, frame):
    np.testing.assert_allclose(from_s2l2(to_s2l2(s, frame), frame), s, atol=TOL)


@PROPERTY
@given(s=stokes_vectors, frame=frames, psi=angles)
def test_frame_independence(s, frame, psi):
    """The same physical vector written in F and in G = F·Rz(ψ) has one S2L2 vector."""
    other = frame @ rz(psi)
    s_other = rotate_rule(s, psi)  # the docs/conventions.md rule, not the library's rotate_stokes
    np.testing.assert_allclose(to_s2l2(s_other, other), to_s2l2(s, frame), atol=TOL)
    # ... and reading the parameters back in G gives the G-frame Stokes vector.
    np.testing.assert_allclose(from_s2l2(to_s2l2(s, frame), other), s_other, atol=TOL)


@PROPERTY
@given(s=stokes_vectors, frame=frames)
def test_norm_and_scalar_channels(s, frame):
    r = to_s2l2(s, frame)
    assert abs((r[1:11] ** 2).sum() - (s[1] ** 2 + s[2] ** 2)) < 1e-11
    assert r[0] == s[0] and r[11] == s[3]


@PROPERTY
@given(s=stokes_vectors, t=stokes_vectors, f1=frames, f2=frames)
def test_gram_formula(s, t, f1, f2):
    c = s[1] + 1j * s[2]
    d = t[1] + 1j * t[2]
    phase = (m_vector(f1) @ np.conj(m_vector(f2))) ** 2
    expected = s[0] * t[0] + s[3] * t[3] + (np.conj(c) * d * phase).real
    assert abs(to_s2l2(s, f1) @ to_s2l2(t, f2) - expected) < 1e-10
    beta = math.acos(np.clip(f1[:, 2] @ f2[:, 2], -1, 1))
    assert abs(abs(phase) - math.cos(beta / 2) ** 4) < 1e-12


@PROPERTY
@given(s=stokes_vectors, t=stokes_vectors, frame=frames, psi=angles)
def test_antipodal_spin_parts_are_orthogonal(s, t, frame, psi):
    antipodal = frame @ rx(math.pi) @ rz(psi)  # z → −z
    np.testing.assert_allclose(antipodal[:, 2], -frame[:, 2], atol=1e-15)
    spin = to_s2l2(s, frame)[1:11] @ to_s2l2(t, antipodal)[1:11]
    assert abs(spin) < 1e-10


def _random_rays(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    rot = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )
    return rng.normal(size=(n, 4)), rot


def _d_matrix(rot: np.ndarray, rng: np.random.Generator, n: int = 200) -> np.ndarray:
    """Least-squares D with S2L2(s; R F) = D S2L2(s; F) over n random rays."""
    s, f = _random_rays(rng, n)
    r = to_s2l2(s, f)
    r_rot = to_s2l2(s, rot @ f)
    d_t, *_ = np.linalg.lstsq(r, r_rot, rcond=None)
    return d_t.T


@FEW
@given(rot=rotations, seed=seeds)
def test_rotation_acts_by_one_orthogonal_matrix(rot, seed):
    rng = np.random.default_rng(seed)
    d = _d_matrix(rot, rng)
    np.testing.assert_allclose(d @ d.T, np.eye(12), atol=1e-10)
    # s0 and s3 are untouched: D = 1 ⊕ D_spin ⊕ 1.
    np.testing.assert_allclose(d[0], np.eye(12)[0], atol=1e-10)
    np.testing.assert_allclose(d[11], np.eye(12)[11], atol=1e-10)
    # Fresh rays (not used to fit D) obey S2L2(R s) = D S2L2(s).
    s, f = _random_rays(rng, 50)
    np.testing.assert_allclose(to_s2l2(s, rot @ f), to_s2l2(s, f) @ d.T, atol=1e-10)


@FEW
@given(r1=rotations, r2=rotations, seed=seeds)
def test_rotation_matrices_compose(r1, r2, seed):
    """D is a representation: D(R1 R2) = D(R1) D(R2)."""
    rng = np.random.default_rng(seed)
    np.testing.assert_allclose(
        _d_matrix(r1 @ r2, rng), _d_matrix(r1, rng) @ _d_matrix(r2, rng), atol=1e-9
    )


@pytest.mark.slow
@PROPERTY
@given(s=stokes_vectors, t=stokes_vectors, f1=frames, f2=frames, rot=rotations)
def test_distance_and_inner_product_rotation_invariant(s, t, f1, f2, rot):
    d = s2l2_distance(s, f1, t, f2)
    assert abs(s2l2_distance(s, rot @ f1, t, rot @ f2) - d) < 1e-10
    inner = to_s2l2(s, f1) @ to_s2l2(t, f2)
    assert abs(to_s2l2(s, rot @ f1) @ to_s2l2(t, rot @ f2) - inner) < 1e-10
    assert abs(d - np.linalg.norm(to_s2l2(s, f1) - to_s2l2(t, f2))) < 1e-12


@PROPERTY
@given(
    s=stokes_vectors,
    t=stokes_vectors,
    frame=frames,
    a=st.floats(-3, 3),
    b=st.floats(-3, 3),
    alpha=angles,
)
def test_fiberwise_linearity(s, t, frame, a, b, alpha):
    np.testing.assert_allclose(
        to_s2l2(a * s + b * t, frame),
        a * to_s2l2(s, frame) + b * to_s2l2(t, frame),
        atol=1e-10,
    )
    # C-linearity of the spin-2 part: c → e^{iα} c multiplies every coefficient by e^{iα}.
    c = (s[1] + 1j * s[2]) * np.exp(1j * alpha)
    turned = np.array([s[0], c.real, c.imag, s[3]])
    r = to_s2l2(s, frame)
    coeff = (r[1:11:2] + 1j * r[2:11:2]) * np.exp(1j * alpha)
    r_turned = to_s2l2(turned, frame)
    np.testing.assert_allclose(r_turned[1:11:2] + 1j * r_turned[2:11:2], coeff, atol=1e-10)


def _minimal_rotation_frame(w: np.ndarray) -> np.ndarray:
    """A frame field that is smooth near +ẑ: rotate I about ẑ × w by the angle to w."""
    w = unit(w)
    axis = np.cross([0.0, 0.0, 1.0], w)
    sin = np.linalg.norm(axis)
    cos = w[2]
    if sin < 1e-300:
        return np.eye(3)
    k = axis / sin
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + sin * kx + (1 - cos) * (kx @ kx)


@pytest.mark.slow
@FEW  # 48 rays per example
@given(s=stokes_vectors, eps=st.sampled_from([1e-3, 1e-6, 1e-9, 0.0]))
def test_continuity_at_theta_phi_poles(s, eps):
    """A smooth field written in the θφ frames (which spin around the pole) has S2L2
    parameters within O(ε) of the pole's, from every azimuth; the θφ Stokes do not."""
    phis = np.linspace(-math.pi, math.pi, 24, endpoint=False)
    jumps = []
    for pole in (1.0, -1.0):
        base = np.eye(3) if pole > 0 else rx(math.pi)
        ref = to_s2l2(s, base)
        for phi in phis:
            w = np.array([eps * math.cos(phi), eps * math.sin(phi), pole * math.sqrt(1 - eps**2)])
            smooth = base @ _minimal_rotation_frame(base.T @ w)  # continuous field, = base at pole
            np.testing.assert_allclose(
                to_s2l2(s, smooth), ref, atol=4 * eps * np.linalg.norm(s[1:3]) + 1e-12
            )
            tp = theta_phi_frame(w)
            s_tp = rotate_stokes(s, smooth, tp)
            r = to_s2l2(s_tp, tp)
            assert np.linalg.norm(r - ref) <= 4 * eps * np.linalg.norm(s[1:3]) + 1e-12
            jumps.append(np.linalg.norm(s_tp[1:3] - s[1:3]))
    if eps > 0 and np.linalg.norm(s[1:3]) > 0.1:  # the θφ Stokes themselves jump
        assert max(jumps) > np.linalg.norm(s[1:3])


@pytest.mark.slow
@PROPERTY
@given(s=stokes_vectors, azimuth=angles, eps=st.sampled_from([1e-4, 1e-8, 0.0]))
def test_continuity_across_duff_plane(s, azimuth, eps):
    """Crossing z = 0 the Duff frame turns (s1, s2) by −4ψ (ψ the azimuth); S2L2 does not."""
    # Just above and just below the plane (−1e-300 < 0 picks the lower branch at ε = 0).
    above = np.array([math.cos(azimuth), math.sin(azimuth), eps])
    below = np.array([math.cos(azimuth), math.sin(azimuth), -eps if eps > 0 else -1e-300])
    s_above = rotate_stokes(s, frame_with_z(above), duff_frame(above))  # a continuous field
    s_below = rotate_stokes(s, frame_with_z(below), duff_frame(below))
    r_above = to_s2l2(s_above, duff_frame(above))
    r_below = to_s2l2(s_below, duff_frame(below))
    # O(ε) with a constant that covers the test frame field's own turning rate (Gram–Schmidt
    # from a helper axis turns up to ≈ 2.3× faster than z near |z_x| = 0.9); a jump is O(1).
    assert np.linalg.norm(r_above - r_below) <= 32 * eps * np.linalg.norm(s) + 1e-12
    # The Duff-frame Stokes parameters jump by |1 − e^{−4iψ}|·|c| (up to O(ε)).
    jump = np.linalg.norm(s_above[1:3] - s_below[1:3])
    expected = abs(1 - np.exp(-4j * azimuth)) * np.linalg.norm(s[1:3])
    assert abs(jump - expected) <= (32 * eps + 1e-12) * (1 + np.linalg.norm(s))


@PROPERTY
@given(
    delta=st.floats(1e-3, math.pi - 1e-3),
    base=rotations,
    renormalize=st.booleans(),
)
def test_two_ray_interpolation_is_cos4(delta, base, renormalize):
    """Rays (1,1,0,0) δ apart, x along the joining great circle: midpoint (1, cos⁴(δ/4), 0, 0)
    in the transported frame (÷ cos(δ/2) when renormalized), in any world pose."""
    f1, f2 = base @ ry(-delta / 2), base @ ry(delta / 2)
    s = np.array([1.0, 1.0, 0.0, 0.0])
    out = interpolate(np.stack([s, s]), np.stack([f1, f2]), np.array([0.5, 0.5]), base, renormalize)
    expected = math.cos(delta / 4) ** 4 / (math.cos(delta / 2) if renormalize else 1.0)
    np.testing.assert_allclose(out, [1.0, expected, 0.0, 0.0], atol=1e-12)


def test_interpolation_reference_values_quoted_in_conventions():
    for deg, value in ((30, 0.966216), (90, 0.728553)):
        delta = math.radians(deg)
        s = np.array([1.0, 1.0, 0.0, 0.0])
        f = np.stack([ry(-delta / 2), ry(delta / 2)])
        out = interpolate(np.stack([s, s]), f, np.array([0.5, 0.5]), np.eye(3))
        assert round(float(out[1]), 6) == value


def test_renormalized_interpolation_matches_parallel_transport_to_fourth_order():
    s = np.array([1.0, 1.0, 0.0, 0.0])
    errors = []
    for delta in (0.2, 0.1, 0.05):
        f = np.stack([ry(-delta / 2), ry(delta / 2)])
        out = interpolate(np.stack([s, s]), f, np.array([0.5, 0.5]), np.eye(3), True)
        errors.append(abs(out[1] - 1.0))
        assert abs(out[1] - 1.0 - delta**4 / 256) < delta**6
    assert errors[0] / errors[1] > 15 and errors[1] / errors[2] > 15  # ∝ δ⁴


@pytest.mark.slow
@PROPERTY
@given(
    data=st.lists(st.tuples(stokes_vectors, frames, st.floats(-2, 2)), min_size=1, max_size=4),
    frame_out=frames,
    renormalize=st.booleans(),
)
def test_interpolate_is_eq24(data, frame_out, renormalize):
    stokes = np.stack([d[0] for d in data])
    fr = np.stack([d[1] for d in data])
    w = np.array([d[2] for d in data])
    summed = sum(wi * to_s2l2(si, fi) for si, fi, wi in data)
    if renormalize:
        lam = np.linalg.norm((w[:, None] * fr[:, :, 2]).sum(0))
        if lam > 1e-6:
            summed = np.concatenate([summed[:1], summed[1:11] / lam, summed[11:]])
        else:
            return  # λ ≈ 0: renormalization undefined (safe_divide gives 0)
    out = interpolate(stokes, fr, w, frame_out, renormalize)
    np.testing.assert_allclose(out, from_s2l2(summed, frame_out), atol=1e-9)


@pytest.mark.slow
@PROPERTY
@given(s=stokes_vectors, frame=frames, psi=angles, rot=rotations)
def test_interpolation_of_one_ray_and_world_independence(s, frame, psi, rot):
    # One ray (weights sum to 1): the ray itself back, in any frame about its z.
    out = interpolate(s[None], frame[None], np.ones(1), frame @ rz(psi))
    np.testing.assert_allclose(out, rotate_rule(s, psi), atol=1e-10)
    # Two rays, world rotated: the same result in the rotated output frame.
    f2 = frame @ ry(0.7) @ rz(psi)
    args = (np.stack([s, s[::-1]]), np.stack([frame, f2]), np.array([0.3, 0.7]))
    mid = frame_with_z(unit(frame[:, 2] + f2[:, 2]), psi)
    rotated = (args[0], rot @ args[1], args[2])
    np.testing.assert_allclose(
        interpolate(*rotated, rot @ mid), interpolate(*args, mid), atol=1e-10
    )


@PROPERTY
@given(s=stokes_vectors, frame=frames)
def test_dop_inside_the_image(s, frame):
    s = s.copy()
    s[0] = abs(s[0]) + np.linalg.norm(s[1:])  # physical
    assert abs(dop(to_s2l2(s, frame)) - degree_of_polarization(s)) < 1e-12
