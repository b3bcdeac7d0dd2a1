"""Frame-free Mueller matrices (nesp_s2l2.mueller; derivations in docs/mueller.md).

The oracle is an independent numpy statement of docs/conventions.md: S2L2 from the pole-free
closed form in complex arithmetic (a = m_x − i m_y, b = m_x + i m_y), the Stokes rotation rule
for frames turned about z, and Stokes vectors of electric fields written in world vectors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from nesp_s2l2 import mueller as mu
from nesp_s2l2.s2l2 import from_s2l2, to_s2l2
from tests.core.core_helpers import FEW, frames, random_rotations, rotate_rule, rz, unit

TOL = 1e-12


def oracle_s2l2(stokes: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """docs/conventions.md, closed form: r_{2m+5} + i r_{2m+6} = c · conj(₂Y₂ₘ(F)/K)."""
    m = (frame[..., :, 0] + 1j * frame[..., :, 1]) / math.sqrt(2)
    a = m[..., 0] - 1j * m[..., 1]
    b = m[..., 0] + 1j * m[..., 1]
    mz = m[..., 2]
    harmonics = [a * a / 2, a * mz, math.sqrt(1.5) * mz * mz, -b * mz, b * b / 2]
    c = stokes[..., 1] + 1j * stokes[..., 2]
    out = [stokes[..., 0]]
    for y in harmonics:
        v = c * np.conj(y)
        out += [v.real, v.imag]
    out.append(stokes[..., 3])
    return np.stack(out, axis=-1)


def turn_matrix(psi: float) -> np.ndarray:
    """C(ψ) as a matrix, from the numpy rotation rule (not the library's rotator)."""
    return np.stack([rotate_rule(e, psi) for e in np.eye(4)], axis=-1)


def field_stokes(e: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """Stokes vector of light linearly polarized along the world vector ``e`` (⊥ z), in F."""
    ex, ey = e @ frame[:, 0], e @ frame[:, 1]
    return np.array([ex * ex + ey * ey, ex * ex - ey * ey, 2 * ex * ey, 0.0])


@pytest.fixture(name="case")
def case_fixture():
    rng = np.random.default_rng(7)
    n = 16
    return {
        "M": rng.normal(size=(n, 4, 4)),
        "Fi": random_rotations(rng, n),
        "Fo": random_rotations(rng, n),
        "s": rng.normal(size=(n, 4)),
        "r": rng.normal(size=(n, 12)),
        "rng": rng,
    }


def test_s2l2_matrix_is_eq13_column_by_column_and_its_transpose_is_the_inverse(case):
    a = mu.s2l2_matrix(case["Fi"])
    assert a.shape == (16, 12, 4)
    for j in range(4):
        e = np.zeros((16, 4))
        e[:, j] = 1
        np.testing.assert_allclose(a[..., j], oracle_s2l2(e, case["Fi"]), atol=TOL)
    np.testing.assert_allclose(
        np.swapaxes(a, -1, -2) @ a, np.broadcast_to(np.eye(4), (16, 4, 4)), atol=TOL
    )
    # Eq. (14) is the transpose: Aᵀ r is S2L2Inv.
    np.testing.assert_allclose(
        (np.swapaxes(a, -1, -2) @ case["r"][..., None])[..., 0],
        from_s2l2(case["r"], case["Fi"]),
        atol=TOL,
    )


def test_frame_free_form_acts_as_stokes_pushed_through_explicit_frames(case):
    """M̃ · S2L2(s; F_i) = S2L2(M s; F_o), S2L2 from the independent closed form."""
    mt = mu.to_s2l2_mueller(case["M"], case["Fi"], case["Fo"])
    assert mt.shape == (16, 12, 12)
    lhs = mu.apply_frame_free(mt, oracle_s2l2(case["s"], case["Fi"]))
    rhs = oracle_s2l2((case["M"] @ case["s"][..., None])[..., 0], case["Fo"])
    np.testing.assert_allclose(lhs, rhs, atol=TOL)


def test_action_on_any_other_vector_projects_it_first(case):
    mt = mu.to_s2l2_mueller(case["M"], case["Fi"], case["Fo"])
    inner = (case["M"] @ from_s2l2(case["r"], case["Fi"])[..., None])[..., 0]
    np.testing.assert_allclose(
        mu.apply_frame_free(mt, case["r"]), to_s2l2(inner, case["Fo"]), atol=TOL
    )
    np.testing.assert_allclose(
        mu.apply_compact(case["M"], case["Fi"], case["Fo"], case["r"]),
        mu.apply_frame_free(mt, case["r"]),
        atol=TOL,
    )


@FEW
@given(frame_in=frames, frame_out=frames, psi_in=st.floats(-4, 4), psi_out=st.floats(-4, 4))
def test_frame_invariance_under_turns_about_either_z(frame_in, frame_out, psi_in, psi_out):
    """G = F·Rz(ψ) on either side, M' = C(ψ_o) M C(ψ_i)ᵀ: M̃ unchanged (poles, Duff plane too)."""
    m = np.random.default_rng(3).normal(size=(4, 4))
    g_in, g_out = frame_in @ rz(psi_in), frame_out @ rz(psi_out)
    m_turned = turn_matrix(psi_out) @ m @ turn_matrix(psi_in).T
    np.testing.assert_allclose(
        mu.to_s2l2_mueller(m_turned, g_in, g_out),
        mu.to_s2l2_mueller(m, frame_in, frame_out),
        atol=TOL,
    )


def test_round_trip_rank_and_norm(case):
    mt = mu.to_s2l2_mueller(case["M"], case["Fi"], case["Fo"])
    np.testing.assert_allclose(
        mu.from_s2l2_mueller(mt, case["Fi"], case["Fo"]), case["M"], atol=TOL
    )
    assert (np.linalg.matrix_rank(mt, tol=1e-9) <= 4).all()
    np.testing.assert_allclose(
        np.linalg.norm(mt, axis=(-2, -1)), np.linalg.norm(case["M"], axis=(-2, -1)), rtol=TOL
    )
    # The singular values of M̃ are those of M, then eight zeros.
    sv = np.linalg.svd(mt, compute_uv=False)
    np.testing.assert_allclose(sv[:, :4], np.linalg.svd(case["M"], compute_uv=False), atol=1e-11)
    np.testing.assert_allclose(sv[:, 4:], 0, atol=1e-11)


def test_composition_holds_exactly_when_the_intermediate_direction_is_shared(case):
    rng = case["rng"]
    f_mid = random_rotations(rng, 16)
    psi = 0.9
    f_mid_turned = f_mid @ rz(psi)  # same direction, another frame
    m1, m2 = case["M"], rng.normal(size=(16, 4, 4))
    m1t = mu.to_s2l2_mueller(m1, case["Fi"], f_mid)
    m2t = mu.to_s2l2_mueller(m2, f_mid_turned, case["Fo"])
    physical = m2 @ turn_matrix(psi) @ m1
    np.testing.assert_allclose(
        m2t @ m1t, mu.to_s2l2_mueller(physical, case["Fi"], case["Fo"]), atol=TOL
    )
    # An intermediate direction that is not shared: M̃₂ M̃₁ is not the composite of anything
    # the two matrices describe (the Gram factor of docs/conventions.md enters).
    other = random_rotations(rng, 16)
    m2t_elsewhere = mu.to_s2l2_mueller(m2, other, case["Fo"])
    gap = np.linalg.norm(
        m2t_elsewhere @ m1t - mu.to_s2l2_mueller(m2 @ m1, case["Fi"], case["Fo"]), axis=(-2, -1)
    )
    assert (gap > 1e-3).all()


def test_pseudo_inverse_swaps_the_frames(case):
    mt = mu.to_s2l2_mueller(case["M"], case["Fi"], case["Fo"])
    np.testing.assert_allclose(
        np.linalg.pinv(mt),
        mu.to_s2l2_mueller(np.linalg.pinv(case["M"]), case["Fo"], case["Fi"]),
        atol=1e-10,
    )


def test_a_global_rotation_acts_by_one_orthogonal_matrix(case):
    rot = random_rotations(case["rng"], 16)
    q = mu.rotation_action(rot)
    eye = np.broadcast_to(np.eye(12), (16, 12, 12))
    np.testing.assert_allclose(q @ np.swapaxes(q, -1, -2), eye, atol=TOL)
    # Block diagonal: spin 0 (s0, s3) untouched, spin 2 (r1..r10) mixed among itself.
    np.testing.assert_allclose(q[:, 0, 0], 1, atol=TOL)
    np.testing.assert_allclose(q[:, 11, 11], 1, atol=TOL)
    np.testing.assert_allclose(q[:, 1:11, [0, 11]], 0, atol=TOL)
    mt = mu.to_s2l2_mueller(case["M"], case["Fi"], case["Fo"])
    rotated = mu.to_s2l2_mueller(case["M"], rot @ case["Fi"], rot @ case["Fo"])
    np.testing.assert_allclose(rotated, q @ mt @ np.swapaxes(q, -1, -2), atol=TOL)
    # A representation: Q(R₁R₂) = Q(R₁)Q(R₂).
    np.testing.assert_allclose(mu.rotation_action(rot[:8] @ rot[8:]), q[:8] @ q[8:], atol=TOL)


def test_rotation_action_rejects_a_reflection():
    with pytest.raises(ValueError, match="rotation"):
        mu.rotation_action(np.diag([1.0, 1.0, -1.0]))


# ---------------------------------------------------------------- the usual Mueller matrices


def test_rotator_is_the_stokes_rotation_rule():
    for psi in (-2.0, -0.3, 0.0, 0.7, 3.0):
        np.testing.assert_allclose(mu.rotator(psi), turn_matrix(psi), atol=TOL)


def test_polarizer_passes_its_axis_and_blocks_the_crossed_one():
    frame = np.eye(3)
    for angle in (0.0, 0.4, 1.2, -0.8):
        p = np.asarray(mu.linear_polarizer(angle))
        along = np.array([math.cos(angle), math.sin(angle), 0.0])
        across = np.array([-math.sin(angle), math.cos(angle), 0.0])
        np.testing.assert_allclose(
            p @ field_stokes(along, frame), field_stokes(along, frame), atol=TOL
        )
        np.testing.assert_allclose(p @ field_stokes(across, frame), 0, atol=TOL)
        np.testing.assert_allclose(p @ p, p, atol=TOL)  # a projector


def test_quarter_wave_retarder_at_45_degrees_makes_circular_light():
    frame = np.eye(3)
    horizontal = field_stokes(np.array([1.0, 0, 0]), frame)
    out = np.asarray(mu.linear_retarder(math.pi / 4, math.pi / 2)) @ horizontal
    np.testing.assert_allclose(out[:3], [1, 0, 0], atol=TOL)
    assert abs(abs(out[3]) - 1) < TOL
    # Half-wave at θ mirrors linear polarization about its axis: 0 → 2θ.
    out = np.asarray(mu.linear_retarder(0.3, math.pi)) @ horizontal
    np.testing.assert_allclose(
        out, field_stokes(np.array([math.cos(0.6), math.sin(0.6), 0]), frame), atol=TOL
    )


def _reflection_geometry(theta_i: float):
    normal = np.array([0.0, 0.0, 1.0])
    d_in = np.array([math.sin(theta_i), 0.0, -math.cos(theta_i)])
    d_out = d_in - 2 * (d_in @ normal) * normal
    frame_in, frame_out = mu.interface_frames(normal, d_in, d_out)
    return normal, d_in, d_out, frame_in, frame_out


def test_reflection_at_brewster_leaves_only_the_s_wave_in_world_terms():
    """At Brewster's angle the reflected light is linearly polarized along s = d_in × n, read
    in an arbitrary frame about d_out after the frame-free form (a field-level oracle)."""
    eta = 1.5
    theta_b = math.atan(eta)
    _, d_in, d_out, frame_in, frame_out = _reflection_geometry(theta_b)
    m = mu.fresnel_reflection(np.array([math.cos(theta_b)]), eta)[0]
    mt = mu.to_s2l2_mueller(m, frame_in, frame_out)
    unpolarized = np.array([1.0, 0, 0, 0])
    r_out = mu.apply_frame_free(mt, oracle_s2l2(unpolarized, frame_in))
    x = unit(np.cross(d_out, [0.3, 1.0, 0.2]))
    reader = np.stack((x, np.cross(d_out, x), d_out), axis=-1)
    s_out = from_s2l2(r_out, reader)
    s_world = unit(np.cross(d_in, [0.0, 0.0, 1.0]))
    expected = field_stokes(s_world, reader) * s_out[0]
    assert s_out[0] > 0.01
    np.testing.assert_allclose(s_out, expected, atol=1e-12)


@pytest.mark.parametrize("eta", [1.5, complex(0.2, 3.0)])
def test_reflection_near_normal_incidence_keeps_the_world_field_direction(eta):
    """Near normal incidence the tangential field is scaled, not turned: light polarized along
    a world vector e leaves polarized along (the tangential part of) e."""
    theta = 1e-4
    normal, d_in, d_out, frame_in, frame_out = _reflection_geometry(theta)
    m = mu.fresnel_reflection(np.array([math.cos(theta)]), eta)[0]
    e = unit(np.array([0.6, 0.8, 0.0]))
    s_out = m @ field_stokes(e, frame_in)
    e_out = unit(e - (e @ d_out) * d_out)
    np.testing.assert_allclose(s_out[:3] / s_out[0], field_stokes(e_out, frame_out)[:3], atol=1e-6)


def test_fresnel_energy_and_total_internal_reflection():
    cos_i = np.linspace(0.05, 1.0, 12)
    r = mu.fresnel_reflection(cos_i, 1.5)
    t = mu.fresnel_transmission(cos_i, 1.5)
    np.testing.assert_allclose(r[:, 0, 0] + t[:, 0, 0], 1, atol=1e-12)
    # Each of the s and p waves conserves energy separately: rows s0 ± s1.
    np.testing.assert_allclose(r[:, 0, 0] + r[:, 0, 1] + t[:, 0, 0] + t[:, 0, 1], 1, atol=1e-12)
    inside = mu.fresnel_reflection(np.array([0.3]), 1 / 1.5)  # beyond the critical angle
    np.testing.assert_allclose(inside[0, :2, :2], [[1, 0], [0, 1]], atol=1e-12)
    assert abs(inside[0, 2, 3]) > 0.1  # TIR turns linear into elliptical light
    np.testing.assert_allclose(mu.fresnel_transmission(np.array([0.3]), 1 / 1.5), 0, atol=1e-15)


def test_fresnel_rejects_a_cosine_outside_the_unit_interval():
    with pytest.raises(ValueError, match=r"cos_theta_i.*1\.2"):
        mu.fresnel_reflection(np.array([0.5, 1.2]), 1.5)


# --------------------------------------------------------- dtypes, autograd, shapes, errors


def test_float32_agrees_with_float64_and_numpy_in_gives_numpy_out(case):
    mt64 = mu.to_s2l2_mueller(case["M"], case["Fi"], case["Fo"])
    assert isinstance(mt64, np.ndarray)
    mt32 = mu.to_s2l2_mueller(
        torch.tensor(case["M"], dtype=torch.float32),
        torch.tensor(case["Fi"], dtype=torch.float32),
        torch.tensor(case["Fo"], dtype=torch.float32),
    )
    assert mt32.dtype == torch.float32
    np.testing.assert_allclose(mt32.numpy(), mt64, atol=1e-5)


def test_gradients_flow_to_the_matrix_and_the_frames(case):
    m = torch.tensor(case["M"][:1], requires_grad=True)
    fo = torch.tensor(case["Fo"][:1], requires_grad=True)
    fi = torch.tensor(case["Fi"][:1], requires_grad=True)
    torch.autograd.gradcheck(
        lambda a, b, c: mu.to_s2l2_mueller(a, c, b, validate=False),
        (m, fo, fi),
        eps=1e-6,
        fast_mode=True,
    )
    mt = mu.to_s2l2_mueller(m, fi, fo).detach().requires_grad_(True)
    torch.autograd.gradcheck(
        lambda a, b, c: mu.from_s2l2_mueller(a, c, b, validate=False),
        (mt, fo, fi),
        eps=1e-6,
        fast_mode=True,
    )


def test_batch_shapes_broadcast_and_bad_shapes_name_the_argument(case):
    mt = mu.to_s2l2_mueller(case["M"][0], case["Fi"][None, :3], case["Fo"][:, None])
    assert mt.shape == (16, 3, 12, 12)
    with pytest.raises(ValueError, match="mueller"):
        mu.to_s2l2_mueller(np.zeros((3, 3)), case["Fi"][0], case["Fo"][0])
    with pytest.raises(ValueError, match="mueller_ff"):
        mu.from_s2l2_mueller(np.zeros((4, 4)), case["Fi"][0], case["Fo"][0])
    with pytest.raises(ValueError, match="frame_in"):
        mu.to_s2l2_mueller(case["M"][0], np.diag([1.0, 1.0, -1.0]), case["Fo"][0])


def test_every_test_that_docs_mueller_names_exists():
    """docs/mueller.md names the test behind each derivation: each name must be a test."""
    import re
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    named = set(re.findall(r"`(test_\w+)`", (repo / "docs" / "mueller.md").read_text()))
    assert len(named) >= 15
    defined = set()
    for path in (repo / "tests").rglob("test_*.py"):
        defined |= set(re.findall(r"^def (test_\w+)", path.read_text(), re.M))
    assert named <= defined, f"docs/mueller.md names missing tests: {sorted(named - defined)}"
