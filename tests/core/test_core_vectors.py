"""Test vectors of docs/conventions.md and the spin-2 harmonics against independent oracles.

Oracles: the closed-form θφ expressions of ₂Y₂ₘ, and moble's ``spherical`` package
(test-only), whose ``sYlm(s, R)`` takes the rotation as a unit QUATERNION. The frame → quaternion
mapping is checked explicitly: the quaternion R of frame F must rotate ẑ to F's z column
(and x̂, ŷ to its x, y columns), and ``from_spherical_coordinates(θ, φ)`` must be the θφ frame.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from nesp_s2l2.frames import theta_phi_frame
from nesp_s2l2.s2l2 import NUM_S2L2, from_s2l2, spin2_harmonics, to_s2l2
from tests.core.core_helpers import PROPERTY, import_oracle, quat_to_matrix, quaternions

spherical = import_oracle("spherical")
quaternionic = import_oracle("quaternionic")

K = math.sqrt(5 / (4 * math.pi))
WIGNER = spherical.Wigner(2)
IDX = slice(WIGNER.Yindex(2, -2), WIGNER.Yindex(2, 2) + 1)

X_HAT_FRAME = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # x=−ẑ, y=ŷ, z=x̂
CASES = [
    (np.eye(3), [1, 1, 0, 0], {0: 1.0, 1: 1.0}),
    (np.eye(3), [1, 0, 1, 0], {0: 1.0, 2: 1.0}),
    (
        X_HAT_FRAME,
        [1, 1, 0, 0],
        {0: 1.0, 1: 0.25, 3: -0.5, 5: math.sqrt(6) / 4, 7: -0.5, 9: 0.25},
    ),
]


def _expected(entries: dict[int, float]) -> np.ndarray:
    r = np.zeros(NUM_S2L2)
    for k, v in entries.items():
        r[k] = v
    return r


def test_x_hat_frame_is_the_theta_phi_frame_at_x_hat():
    """The third CONVENTIONS vector's frame (z = x̂, x = −ẑ, y = ŷ, as columns) is the θφ
    frame at θ = π/2, φ = 0: e_θ = (cosθ cosφ, cosθ sinφ, −sinθ), e_φ = (−sinφ, cosφ, 0)."""
    np.testing.assert_allclose(theta_phi_frame(np.array([1.0, 0.0, 0.0])), X_HAT_FRAME, atol=1e-15)
    np.testing.assert_allclose(X_HAT_FRAME.T @ X_HAT_FRAME, np.eye(3), atol=0)
    assert np.linalg.det(X_HAT_FRAME) == 1.0


@pytest.mark.parametrize("frame, stokes, entries", CASES)
@pytest.mark.parametrize("kind", ["numpy", "torch64", "torch32"])
def test_conventions_test_vectors(frame, stokes, entries, kind):
    expected = _expected(entries)
    if kind == "numpy":
        r = to_s2l2(np.array(stokes, float), frame)
        assert isinstance(r, np.ndarray)
        np.testing.assert_allclose(r, expected, atol=1e-12)
        np.testing.assert_allclose(from_s2l2(r, frame), stokes, atol=1e-12)
    else:
        dtype = torch.float64 if kind == "torch64" else torch.float32
        tol = 1e-12 if dtype == torch.float64 else 1e-6
        s = torch.tensor(stokes, dtype=dtype)
        f = torch.tensor(frame, dtype=dtype)
        r = to_s2l2(s, f)
        assert r.dtype == dtype and r.shape == (12,)
        torch.testing.assert_close(r, torch.tensor(expected, dtype=dtype), atol=tol, rtol=0)
        torch.testing.assert_close(from_s2l2(r, f), s, atol=tol, rtol=0)


def test_third_vector_value_quoted_in_conventions():
    r = to_s2l2(np.array([1.0, 1, 0, 0]), X_HAT_FRAME)
    assert round(float(r[5]), 6) == 0.612372


def _closed_form_theta_phi(theta: float, phi: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    e = np.exp(1j * phi)
    return np.array(
        [
            math.sqrt(5 / (64 * math.pi)) * (1 + c) ** 2 * e**-2,
            -math.sqrt(5 / (16 * math.pi)) * s * (1 + c) * e**-1,
            math.sqrt(15 / (32 * math.pi)) * s * s,
            -math.sqrt(5 / (16 * math.pi)) * s * (1 - c) * e,
            math.sqrt(5 / (64 * math.pi)) * (1 - c) ** 2 * e**2,
        ]
    )


def _harmonics(frame) -> np.ndarray:
    re, im = spin2_harmonics(torch.as_tensor(np.asarray(frame, dtype=np.float64)))
    return K * (re + 1j * im).numpy()


@PROPERTY
@given(theta=st.floats(1e-6, math.pi - 1e-6), phi=st.floats(-math.pi, math.pi))
def test_harmonics_match_theta_phi_closed_forms(theta, phi):
    w = [math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)]
    frame = theta_phi_frame(np.array(w))
    np.testing.assert_allclose(_harmonics(frame), _closed_form_theta_phi(theta, phi), atol=1e-12)


def test_frame_to_quaternion_mapping():
    """quaternionic's from_rotation_matrix/to_rotation_matrix use column vectors: R x̂ = x."""
    rng = np.random.default_rng(3)
    q = quaternionic.array(rng.normal(size=(20, 4))).normalized
    frames = q.to_rotation_matrix
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = 1.0
        rotated = q.rotate(e)  # q e q̄ for each quaternion
        np.testing.assert_allclose(rotated, frames[:, :, axis], atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-12)
    # Our own quaternion → matrix formula (used by the strategies) agrees.
    np.testing.assert_allclose(np.stack([quat_to_matrix(v) for v in q.ndarray]), frames, atol=1e-14)
    # from_spherical_coordinates(θ, φ) = Rz(φ)·Ry(θ) is exactly the θφ frame.
    theta, phi = 0.7, 1.9
    qs = quaternionic.array.from_spherical_coordinates(theta, phi)
    w = np.array(
        [math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)]
    )
    np.testing.assert_allclose(qs.to_rotation_matrix, theta_phi_frame(w), atol=1e-14)


@PROPERTY
@given(q=quaternions)
def test_harmonics_match_spherical_at_random_rotations(q):
    rq = quaternionic.array(np.array(q, dtype=np.float64)).normalized
    frame = rq.to_rotation_matrix
    oracle = WIGNER.sYlm(2, rq)[IDX]
    np.testing.assert_allclose(_harmonics(frame), oracle, atol=1e-14)


def test_harmonics_match_spherical_batched_and_to_s2l2_definition():
    rng = np.random.default_rng(11)
    rq = quaternionic.array(rng.normal(size=(500, 4))).normalized
    frames = rq.to_rotation_matrix
    oracle = WIGNER.sYlm(2, rq)[:, IDX]  # (500, 5)
    np.testing.assert_allclose(_harmonics(frames), oracle, atol=1e-14)
    # r_{2m+5} + i r_{2m+6} = sqrt(4π/5) c conj(₂Y₂ₘ(F)) straight from the oracle.
    stokes = rng.normal(size=(500, 4))
    c = stokes[:, 1] + 1j * stokes[:, 2]
    coeff = math.sqrt(4 * math.pi / 5) * c[:, None] * np.conj(oracle)
    r = to_s2l2(stokes, frames)
    np.testing.assert_allclose(r[:, 1:11:2], coeff.real, atol=1e-13)
    np.testing.assert_allclose(r[:, 2:11:2], coeff.imag, atol=1e-13)
    np.testing.assert_allclose(r[:, 0], stokes[:, 0])
    np.testing.assert_allclose(r[:, 11], stokes[:, 3])
    # S2L2Inv: s1 + i s2 = sqrt(4π/5) Σ_m (r_{2m+5} + i r_{2m+6}) ₂Y₂ₘ(F)
    sigma = math.sqrt(4 * math.pi / 5) * (coeff * oracle).sum(-1)
    back = from_s2l2(r, frames)
    np.testing.assert_allclose(back[:, 1], sigma.real, atol=1e-13)
    np.testing.assert_allclose(back[:, 2], sigma.imag, atol=1e-13)


@PROPERTY
@given(q=quaternions)
def test_harmonics_normalized(q):
    y = _harmonics(quat_to_matrix(q))
    assert abs((np.abs(y) ** 2).sum() - 5 / (4 * math.pi)) < 1e-13


def test_harmonics_at_identity():
    """F = I: m = (1, i, 0)/√2, so only ₂Y₂,₋₂ = K is non-zero."""
    y = _harmonics(np.eye(3))
    np.testing.assert_allclose(y, [K, 0, 0, 0, 0], atol=1e-15)
