"""Frame fields and the Stokes rotation rule (docs/conventions.md, "Frame fields").

Oracles: the spherical-angle formula of the θφ frame, the Duff formula re-typed in numpy
and Mitsuba's own ``coordinate_system`` / ``mueller`` (scalar variant, float32; accessed as
``mitsuba.scalar_rgb`` so the process-wide variant is left alone), and the Rz(ψ) rule.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from nesp_s2l2.frames import (
    camera_frame,
    duff_frame,
    frame_from_columns,
    rotate_stokes,
    spin_phase,
    theta_phi_frame,
)
from tests.core.core_helpers import (
    PROPERTY,
    SQRT_HALF,
    angles,
    directions,
    frames,
    rotate_rule,
    rz,
    stokes_vectors,
    unit,
)


def assert_rotation(frame: np.ndarray, atol: float = 1e-12) -> None:
    """Orthonormal and right-handed: FᵀF = I and x × y = z."""
    np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=atol)
    np.testing.assert_allclose(np.cross(frame[:, 0], frame[:, 1]), frame[:, 2], atol=atol)


@PROPERTY
@given(theta=st.floats(1e-6, math.pi - 1e-6), phi=st.floats(-math.pi, math.pi))
def test_theta_phi_frame_matches_spherical_angles(theta, phi):
    ct, st_, cp, sp = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    w = np.array([st_ * cp, st_ * sp, ct])
    f = theta_phi_frame(3.0 * w)  # any length: normalized internally
    np.testing.assert_allclose(f[:, 0], [ct * cp, ct * sp, -st_], atol=1e-12)
    np.testing.assert_allclose(f[:, 1], [-sp, cp, 0.0], atol=1e-12)
    np.testing.assert_allclose(f[:, 2], w, atol=1e-12)


def test_theta_phi_frame_at_the_poles_uses_phi_zero():
    np.testing.assert_allclose(theta_phi_frame(np.array([0.0, 0, 1])), np.eye(3), atol=0)
    south = theta_phi_frame(np.array([0.0, 0, -2]))
    np.testing.assert_allclose(south, [[-1, 0, 0], [0, 1, 0], [0, 0, -1]], atol=0)
    assert_rotation(south)


def _duff_formula(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sign = 1.0 if n[2] >= 0 else -1.0
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    x = np.array([1 + sign * n[0] ** 2 * a, sign * b, -sign * n[0]])
    y = np.array([b, sign + n[1] ** 2 * a, -n[1]])
    return x, y


def test_duff_frame_check_vector():
    f = duff_frame(np.array([SQRT_HALF, 0.0, SQRT_HALF]))
    np.testing.assert_allclose(f[:, 0], [SQRT_HALF, 0, -SQRT_HALF], atol=1e-15)
    np.testing.assert_allclose(f[:, 1], [0, 1, 0], atol=1e-15)


@PROPERTY
@given(n=directions)
def test_duff_frame_matches_formula(n):
    f = duff_frame(n)
    x, y = _duff_formula(n)
    np.testing.assert_allclose(f[:, 0], x, atol=1e-12)
    np.testing.assert_allclose(f[:, 1], y, atol=1e-12)
    np.testing.assert_allclose(f[:, 2], n, atol=1e-12)


@PROPERTY
@given(n=directions)
def test_duff_frame_matches_mitsuba_coordinate_system(n):
    mi = pytest.importorskip("mitsuba")
    v = mi.scalar_rgb
    x, y = v.coordinate_system(v.Vector3f(*[float(c) for c in n]))
    f = duff_frame(n)
    np.testing.assert_allclose(f[:, 0], np.array(x), atol=2e-6)
    np.testing.assert_allclose(f[:, 1], np.array(y), atol=2e-6)


def test_camera_frame_conventions_example():
    """Mitsuba's default sensor: looks along +z with up +y → x = −x̂, y = ŷ, z = −ẑ."""
    f = camera_frame(np.array([0.0, 0, 1]), np.array([0.0, 1, 0]))
    np.testing.assert_allclose(f, [[-1, 0, 0], [0, 1, 0], [0, 0, -1]], atol=1e-15)
    assert_rotation(f)


@PROPERTY
@given(d=directions, up=directions)
def test_camera_frame_definition(d, up):
    cross = np.cross(d, up)
    if np.linalg.norm(cross) <= 1e-9:
        with pytest.raises(ValueError, match="parallel"):
            camera_frame(d, up)
        return
    if np.linalg.norm(cross) < 1e-3:
        return  # nearly parallel: defined, but x is ill-conditioned
    f = camera_frame(2 * d, up)
    x = unit(cross)
    np.testing.assert_allclose(f[:, 2], -d, atol=1e-12)  # light propagates towards the camera
    np.testing.assert_allclose(f[:, 0], x, atol=1e-12)
    np.testing.assert_allclose(f[:, 1], np.cross(-d, x), atol=1e-12)
    assert f[:, 1] @ up > 0  # the image "up" direction
    assert_rotation(f)


def test_camera_frame_broadcasts_one_up_vector():
    d = unit(np.random.default_rng(0).normal(size=(4, 5, 3)))
    f = camera_frame(d, np.array([0.0, 0.0, 1.0]))
    assert f.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(f[..., :, 2], -d, atol=1e-12)


@PROPERTY
@given(z=directions)
def test_all_frame_fields_are_orthonormal_right_handed(z):
    for field in (theta_phi_frame, duff_frame):
        f = field(z)
        assert_rotation(f)
        np.testing.assert_allclose(f[:, 2], z, atol=1e-12)
    for dtype in (torch.float32, torch.float64):
        f = duff_frame(torch.tensor(z, dtype=dtype))
        assert f.dtype == dtype and f.shape == (3, 3)


@PROPERTY
@given(s=stokes_vectors, frame=frames, psi=angles)
def test_rotate_stokes_follows_rz_rule(s, frame, psi):
    np.testing.assert_allclose(
        rotate_stokes(s, frame, frame @ rz(psi)), rotate_rule(s, psi), atol=1e-12
    )
    p, q = spin_phase(torch.tensor(frame @ rz(psi)), torch.tensor(frame))
    assert abs(complex(p, q) - np.exp(-1j * psi)) < 1e-12


@pytest.mark.slow
@PROPERTY
@given(s=stokes_vectors, frame=frames, a=angles, b=angles)
def test_rotate_stokes_composes_and_inverts(s, frame, a, b):
    g, h = frame @ rz(a), frame @ rz(a + b)
    via = rotate_stokes(rotate_stokes(s, frame, g), g, h)
    np.testing.assert_allclose(via, rotate_stokes(s, frame, h), atol=1e-12)
    np.testing.assert_allclose(rotate_stokes(rotate_stokes(s, frame, g), g, frame), s, atol=1e-12)
    # A half turn of the frame leaves (s1, s2) unchanged; a quarter turn flips its sign.
    np.testing.assert_allclose(rotate_stokes(s, frame, frame @ rz(math.pi)), s, atol=1e-12)
    flipped = s * np.array([1, -1, -1, 1])
    np.testing.assert_allclose(
        rotate_stokes(s, frame, frame @ rz(math.pi / 2)), flipped, atol=1e-12
    )


@PROPERTY
@given(s=stokes_vectors, z=directions)
def test_rotate_stokes_matches_mitsuba_mueller(s, z):
    """Mitsuba's rotate_stokes_basis(w, x_from, x_to) (w = propagation) is the same rule."""
    mi = pytest.importorskip("mitsuba")
    v = mi.scalar_rgb
    f_from, f_to = duff_frame(z), theta_phi_frame(z)
    m = np.array(
        v.mueller.rotate_stokes_basis(
            v.Vector3f(*[float(c) for c in z]),
            v.Vector3f(*[float(c) for c in f_from[:, 0]]),
            v.Vector3f(*[float(c) for c in f_to[:, 0]]),
        )
    )
    np.testing.assert_allclose(
        rotate_stokes(s, f_from, f_to), m @ s, atol=2e-5 * (1 + np.abs(s).max())
    )


def test_rotate_stokes_broadcasts_batches():
    rng = np.random.default_rng(1)
    z = unit(rng.normal(size=(6, 3)))
    s = rng.normal(size=(2, 1, 4))
    out = rotate_stokes(s, duff_frame(z), theta_phi_frame(z))
    assert out.shape == (2, 6, 4)
    np.testing.assert_allclose(
        out[1, 3], rotate_stokes(s[1, 0], duff_frame(z[3]), theta_phi_frame(z[3]))
    )


def test_frame_from_columns():
    x, y, z = torch.eye(3)
    f = frame_from_columns(x, y, z)
    torch.testing.assert_close(f, torch.eye(3))
    f = frame_from_columns(
        torch.tensor([0.0, 1, 0]), torch.tensor([1.0, 0, 0]), torch.tensor([0.0, 0, 1])
    )
    torch.testing.assert_close(f[:, 0], torch.tensor([0.0, 1, 0]))  # columns, not rows
