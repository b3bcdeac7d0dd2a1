"""data_gen.mueller and nesp_s2l2.mueller against Mitsuba 3 (``mi.mueller`` and its BSDFs).

Frame correspondences used below (mitsuba/include/mitsuba/render/mueller.h and
src/bsdfs/*.cpp): a Mitsuba Stokes basis vector b for travel direction d is our frame
[b, d × b, d]; ``specular_reflection`` / ``specular_transmission`` are written in the s/p
bases with b = normalize(n × d), which is our ``interface_frames`` x turned by 180° (x → −x,
y → −y: Stokes vectors unchanged); BSDF matrices end in ``stokes_basis`` = Duff frames.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("mitsuba")

from data_gen.mueller import (  # noqa: E402
    bsdf_mueller,
    delta_bsdf_mueller,
    load_bsdf,
    mitsuba_frames,
    mueller_function,
)
from data_gen.variant import SCALAR_VARIANT, set_variant  # noqa: E402
from nesp_s2l2 import mueller as nm  # noqa: E402
from nesp_s2l2.frames import duff_frame, theta_phi_frame  # noqa: E402
from nesp_s2l2.rotations import rot_z  # noqa: E402

pytestmark = pytest.mark.mitsuba

F32 = 2e-6  # Mitsuba computes in float32


@pytest.fixture(scope="module", name="mi")
def mi_fixture():
    set_variant(SCALAR_VARIANT)
    import mitsuba

    return mitsuba


def _arr(m) -> np.ndarray:
    return np.array(m, dtype=np.float64)


def _hemisphere(rng: np.random.Generator, n: int, sign: float = 1.0) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    v[:, 2] = sign * np.abs(v[:, 2]) + sign * 0.05
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _random_frames(z: np.ndarray, seed: int) -> np.ndarray:
    """Duff frames of z turned about z by random angles: F · Rz(ψ)."""
    psi = torch.from_numpy(np.random.default_rng(seed).uniform(0, 2 * np.pi, len(z)))
    return np.asarray(duff_frame(z)) @ rot_z(psi).numpy()


def _mitsuba_sp_frame(n: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Mitsuba's s/p basis b = normalize(n × d) as our frame [b, d × b, d]."""
    b = np.cross(n, d)
    b /= np.linalg.norm(b, axis=-1, keepdims=True)
    return np.stack([b, np.cross(d, b), d], axis=-1)


# ------------------------------------------------------------- the usual matrices vs mi.mueller

ANGLES = [0.0, 0.3, -1.1, 0.5 * np.pi, 2.5]


def test_rotator_matches_mitsuba(mi):
    for a in ANGLES:
        np.testing.assert_allclose(nm.rotator(a).numpy(), _arr(mi.mueller.rotator(a)), atol=F32)


def test_linear_polarizer_matches_mitsuba_rotated_element(mi):
    for a in ANGLES:
        ref = _arr(mi.mueller.rotated_element(a, mi.mueller.linear_polarizer(1.0)))
        np.testing.assert_allclose(nm.linear_polarizer(a).numpy(), ref, atol=F32)


def test_linear_retarder_matches_mitsuba(mi):
    for a in ANGLES:
        for delta in (0.4, 0.5 * np.pi, 2.0):
            ref = _arr(mi.mueller.rotated_element(a, mi.mueller.linear_retarder(delta)))
            np.testing.assert_allclose(nm.linear_retarder(a, delta).numpy(), ref, atol=F32)


COS = np.array([1.0, 0.93, 0.7, 0.45, 0.2, 0.04])


@pytest.mark.parametrize(
    "eta",
    [1.5, 1 / 1.5, 1.33, complex(0.2, 3.0), complex(1.1, 2.2), complex(2.6, 0.4)],
    ids=["glass", "glass-inside-TIR", "water", "silver-like", "gold-like", "lossy"],
)
def test_specular_reflection_matches_mitsuba(mi, eta):
    """Same matrix in the same s/p frames (frame map checked too); kills a sign error in the
    s3 coupling (conductors, TIR), in B = (Rs − Rp)/2, or an s/p swap."""
    ours = nm.fresnel_reflection(COS.copy(), eta)
    for k, c in enumerate(COS):
        m_eta = mi.Complex2f(eta.real, eta.imag) if isinstance(eta, complex) else eta
        ref = _arr(mi.mueller.specular_reflection(float(c), m_eta))
        np.testing.assert_allclose(ours[k], ref, atol=5 * F32, err_msg=f"cos={c}")
    # Frame correspondence at an oblique incidence: Mitsuba's s/p frame = ours turned by π.
    n = np.array([0.0, 0.0, 1.0])
    d_in = np.array([0.6, 0.0, -0.8])
    d_out = np.array([0.6, 0.0, 0.8])
    ours_in, ours_out = nm.interface_frames(n, d_in, d_out)
    turn = np.diag([-1.0, -1.0, 1.0])
    np.testing.assert_allclose(_mitsuba_sp_frame(n, d_in), ours_in @ turn, atol=1e-15)
    np.testing.assert_allclose(_mitsuba_sp_frame(n, d_out), ours_out @ turn, atol=1e-15)


def test_normal_incidence_mirror_is_diag_1_1_m1_m1():
    """x_o = x_i = s, z_o = −z_i, y_o = −y_i: tangential field r E → |r|² diag(1, 1, −1, −1)."""
    for eta in (1.5, complex(0.2, 3.0)):
        r = (1 - eta) / (1 + eta)
        want = abs(r) ** 2 * np.diag([1.0, 1.0, -1.0, -1.0])
        np.testing.assert_allclose(nm.fresnel_reflection(np.array([1.0]), eta)[0], want, atol=1e-14)


@pytest.mark.parametrize("eta", [1.5, 1 / 1.5, 1.33])
def test_specular_transmission_matches_mitsuba(mi, eta):
    """Includes the irradiance factor η cos θt / cos θi (R + T = 1 on s0)."""
    cos = COS[COS > (np.sqrt(1 - eta**2) if eta < 1 else 0.0) + 1e-3]
    ours = nm.fresnel_transmission(cos.copy(), eta)
    refl = nm.fresnel_reflection(cos.copy(), eta)
    for k, c in enumerate(cos):
        ref = _arr(mi.mueller.specular_transmission(float(c), eta))
        np.testing.assert_allclose(ours[k], ref, atol=5 * F32, err_msg=f"cos={c}")
    np.testing.assert_allclose(ours[:, 0, 0] + refl[:, 0, 0], 1.0, atol=1e-12)


# ---------------------------------------------------------------- BSDF matrices, frame-free

EVAL_BSDFS = {
    "pplastic": {"type": "pplastic", "diffuse_reflectance": 0.4, "alpha": 0.25},
    "roughconductor": {"type": "roughconductor", "material": "Au", "alpha": 0.3},
}
# roughdielectric is left out: in Mitsuba 3.9 its polarized eval is a pure depolarizer
# (only M[0, 0] is non-zero), so no frame can be confused there.


def _frame_free(m, f_out, f_in) -> np.ndarray:
    return np.asarray(nm.to_s2l2_mueller(m, f_in, f_out))


def _assert_same_frame_free(a: np.ndarray, b: np.ndarray, scale: float) -> None:
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("name", list(EVAL_BSDFS))
def test_eval_frame_free_does_not_depend_on_the_frames(mi, name):
    """M̃ from Mitsuba's bases, θφ frames and random frames about each z agree to 1e-12."""
    rng = np.random.default_rng(1)
    wi = _hemisphere(rng, 24)
    wo = _hemisphere(rng, 24)
    bsdf = load_bsdf(EVAL_BSDFS[name])
    m0, fi0, fo0 = bsdf_mueller(bsdf, wi, wo)
    np.testing.assert_allclose(fi0, np.asarray(duff_frame(-wi)), atol=1e-15)
    np.testing.assert_allclose(fo0, np.asarray(duff_frame(wo)), atol=1e-15)
    assert np.abs(m0).max() > 1e-3
    m1, fi1, fo1 = bsdf_mueller(bsdf, wi, wo, theta_phi_frame, theta_phi_frame)
    m2, fi2, fo2 = bsdf_mueller(bsdf, wi, wo, _random_frames(-wi, 2), _random_frames(wo, 3))
    assert np.abs(m1 - m0).max() > 1e-4  # the frames really differ
    ref = _frame_free(m0, fo0, fi0)
    scale = np.abs(ref).max()
    _assert_same_frame_free(_frame_free(m1, fo1, fi1), ref, scale)
    _assert_same_frame_free(_frame_free(m2, fo2, fi2), ref, scale)
    np.testing.assert_array_equal(mueller_function(bsdf)(wi, wo, fi2, fo2), m2)


DELTA_BSDFS = {
    "conductor": ({"type": "conductor", "material": "Cu"}, None),
    "dielectric-R": ({"type": "dielectric", "int_ior": 1.5, "ext_ior": 1.0}, "reflection"),
    "dielectric-T": ({"type": "dielectric", "int_ior": 1.5, "ext_ior": 1.0}, "transmission"),
    "polarizer": ({"type": "polarizer", "theta": 30.0}, None),
    "retarder": ({"type": "retarder", "theta": 20.0, "delta": 70.0}, None),
}


@pytest.mark.parametrize("name", list(DELTA_BSDFS))
def test_delta_frame_free_does_not_depend_on_the_frames(mi, name):
    plugin, lobe = DELTA_BSDFS[name]
    rng = np.random.default_rng(4)
    wi = _hemisphere(rng, 12)
    if name.startswith("dielectric"):
        wi[6:] = _hemisphere(rng, 6, -1.0)  # lit from inside too (TIR rows give 0)
    bsdf = load_bsdf(plugin)
    m0, fi0, fo0, wo = delta_bsdf_mueller(bsdf, wi, lobe=lobe)
    assert np.abs(m0).max() > 1e-2
    m1, fi1, fo1, wo1 = delta_bsdf_mueller(bsdf, wi, theta_phi_frame, theta_phi_frame, lobe=lobe)
    m2, fi2, fo2, _ = delta_bsdf_mueller(
        bsdf, wi, _random_frames(-wi, 5), lambda z: _random_frames(z, 6), lobe=lobe
    )
    np.testing.assert_array_equal(wo1, wo)
    ref = _frame_free(m0, fo0, fi0)
    scale = np.abs(ref).max()
    _assert_same_frame_free(_frame_free(m1, fo1, fi1), ref, scale)
    _assert_same_frame_free(_frame_free(m2, fo2, fi2), ref, scale)


# -------------------------------------------------------------------- physics through the BSDFs


def test_smooth_conductor_in_interface_frames_is_fresnel_reflection(mi):
    """Kills: frame_in with z = +wi, wi/wo swapped, transposed M, a wrong s3 sign."""
    eta = complex(0.2, 3.0)
    rng = np.random.default_rng(7)
    wi = _hemisphere(rng, 10)
    plugin = {"type": "conductor", "eta": eta.real, "k": eta.imag}
    n = np.broadcast_to([0.0, 0.0, 1.0], wi.shape)
    m_mi, _, _, wo = delta_bsdf_mueller(plugin, wi)
    np.testing.assert_allclose(wo, wi * [-1, -1, 1], atol=0)
    f_in, f_out = nm.interface_frames(n, -wi, wo)
    m, _, _, _ = delta_bsdf_mueller(plugin, wi, f_in, f_out)
    np.testing.assert_allclose(m, nm.fresnel_reflection(wi[:, 2].copy(), eta), atol=5 * F32)
    assert np.abs(m[:, 2, 3]).max() > 0.1  # the s3 coupling is really tested


def test_smooth_dielectric_in_interface_frames_is_fresnel(mi):
    """Reflection from both sides (TIR inside) and transmission times the radiance factor
    (n_t/n_i)² (Mitsuba's η_ti² in radiance mode): kills a 1/η² or missing factor."""
    eta = 1.5
    rng = np.random.default_rng(8)
    wi = np.concatenate([_hemisphere(rng, 6), _hemisphere(rng, 6, -1.0)])
    side = np.sign(wi[:, 2])
    n = np.stack([np.zeros(12), np.zeros(12), side], axis=-1)
    eta_side = np.where(side > 0, eta, 1 / eta)
    cos = np.abs(wi[:, 2])
    plugin = {"type": "dielectric", "int_ior": eta, "ext_ior": 1.0}
    for lobe in ("reflection", "transmission"):
        _, _, _, wo = delta_bsdf_mueller(plugin, wi, lobe=lobe)
        f_in, f_out = nm.interface_frames(n, -wi, wo)
        m, _, _, _ = delta_bsdf_mueller(plugin, wi, f_in, f_out, lobe=lobe)
        for k in range(12):
            if lobe == "reflection":
                want = nm.fresnel_reflection(cos[k : k + 1], eta_side[k])[0]
            else:
                want = nm.fresnel_transmission(cos[k : k + 1], eta_side[k])[0] * eta_side[k] ** 2
                if np.abs(want).max() > 0:  # Snell's law in float64
                    assert np.cross(wo[k], n[k]) @ np.cross(-wi[k], n[k]) > 0
            tol = 5 * F32 if lobe == "reflection" else 5e-5  # float32 refraction in Mitsuba
            np.testing.assert_allclose(m[k], want, atol=tol, err_msg=f"{lobe} row {k}")
    tir = (side < 0) & (cos < np.sqrt(1 - 1 / eta**2))
    assert tir.any() and np.abs(m[tir]).max() == 0


@pytest.mark.parametrize("theta_deg", [0.0, 30.0, -65.0])
def test_polarizer_bsdf_is_linear_polarizer(mi, theta_deg):
    """Normal incidence from either side. Mitsuba 3.9's polarizer.cpp absorbs along
    a = (sin θ, cos θ, 0) and transmits along t = forward × a, i.e. ±(cos θ, −sin θ, 0) in the
    local frame whichever way the light goes; in a frame F with z = travel this is
    linear_polarizer at atan2(t·y_F, t·x_F). Kills frames confused between the two sides
    (handedness, z = +wi) and a polarizer angle in the wrong frame."""
    plugin = {"type": "polarizer", "theta": theta_deg}
    th = np.deg2rad(theta_deg)
    t = np.array([np.cos(th), -np.sin(th), 0.0])
    for z in (1.0, -1.0):
        wi = np.array([[0.0, 0.0, -z]])  # the light travels along z·ẑ
        frame = np.diag([1.0, z, z])[None]  # [x̂, z·ŷ, z·ẑ], right-handed
        m, fi, fo, wo = delta_bsdf_mueller(plugin, wi, frame, frame)
        np.testing.assert_allclose(wo, -wi)
        want = nm.linear_polarizer(np.arctan2(t @ frame[0, :, 1], t @ frame[0, :, 0])).numpy()
        np.testing.assert_allclose(m[0], want, atol=F32, err_msg=f"travel along {z:+}z")


def test_retarder_bsdf_is_mitsuba_retarder_at_normal_incidence(mi):
    theta, delta = 20.0, 70.0
    wi = np.array([[0.0, 0.0, -1.0]])
    m, _, _, _ = delta_bsdf_mueller(
        {"type": "retarder", "theta": theta, "delta": delta}, wi, np.eye(3)[None], np.eye(3)[None]
    )
    ref = _arr(
        mi.mueller.rotated_element(np.deg2rad(theta), mi.mueller.linear_retarder(np.deg2rad(delta)))
    )
    np.testing.assert_allclose(m[0], ref, atol=F32)


def test_pplastic_diffuse_has_the_light_cosine_and_both_transmissions(mi):
    """eval = ρ/π · cos θ_wi · (1 − R(wi)) (1 − R(wo)) on s0 (specular lobe off): the cosine is
    the LIGHT's; and the outgoing light is p-polarized (s1 < 0 in the s/p frame)."""
    eta, rho = 1.5, 0.4
    plugin = {
        "type": "pplastic",
        "diffuse_reflectance": rho,
        "specular_reflectance": 0.0,
        "int_ior": eta,
        "ext_ior": 1.0,
    }
    rng = np.random.default_rng(9)
    wi, wo = _hemisphere(rng, 8), _hemisphere(rng, 8)
    wi[:, 2] *= 3
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)  # cos θ_wi ≠ cos θ_wo
    m, _, _ = bsdf_mueller(plugin, wi, wo)
    r_i = nm.fresnel_reflection(wi[:, 2].copy(), eta)[:, 0, 0]
    r_o = nm.fresnel_reflection(wo[:, 2].copy(), eta)[:, 0, 0]
    want = rho / np.pi * wi[:, 2] * (1 - r_i) * (1 - r_o)
    np.testing.assert_allclose(m[:, 0, 0], want, rtol=1e-5)
    n = np.broadcast_to([0.0, 0.0, 1.0], wo.shape)
    # s/p frame of the exit: plane of wo and n (d_in: the refracted ray from inside).
    _, f_out = nm.interface_frames(n, wo * [1, 1, -1], wo)
    m_sp, _, _ = bsdf_mueller(plugin, wi, wo, None, f_out)
    assert (m_sp[:, 1, 0] < 0).all()


def test_mirror_configuration_of_pplastic_specular_is_fresnel_up_to_scale(mi):
    """Microfacet lobe at H = n: M ∝ fresnel_reflection in interface frames (eval path)."""
    plugin = {
        "type": "pplastic",
        "diffuse_reflectance": 0.0,
        "alpha": 0.3,
        "int_ior": 1.5,
        "ext_ior": 1.0,
    }
    rng = np.random.default_rng(10)
    wi = _hemisphere(rng, 6)
    wo = wi * [-1, -1, 1]
    f_in, f_out = nm.interface_frames(np.broadcast_to([0.0, 0.0, 1.0], wi.shape), -wi, wo)
    m, _, _ = bsdf_mueller(plugin, wi, wo, f_in, f_out)
    f = nm.fresnel_reflection(wi[:, 2].copy(), 1.5)
    scale = m[:, 0, 0] / f[:, 0, 0]
    np.testing.assert_allclose(m, scale[:, None, None] * f, atol=1e-5 * scale.max())


def test_wavelength_is_used(mi):
    wi = np.array([[0.3, 0.0, np.sqrt(0.91)]])
    plugin = {"type": "conductor", "material": "Au"}
    blue = delta_bsdf_mueller(plugin, wi, wavelength=450.0)[0][0, 0, 0]
    red = delta_bsdf_mueller(plugin, wi, wavelength=650.0)[0][0, 0, 0]
    assert red > blue + 0.3  # gold: ~0.38 at 450 nm, ~0.95 at 650 nm


# ------------------------------------------------------------------------------- input checks


def test_bad_inputs_raise_value_errors_naming_them(mi):
    wi = np.array([[0.0, 0.6, 0.8]])
    plugin = EVAL_BSDFS["pplastic"]
    with pytest.raises(ValueError, match="wi: expected shape"):
        bsdf_mueller(plugin, wi[0], wi)
    with pytest.raises(ValueError, match="wo: expected unit"):
        bsdf_mueller(plugin, wi, 2 * wi)
    with pytest.raises(ValueError, match="wo: expected 1 directions"):
        bsdf_mueller(plugin, wi, np.concatenate([wi, wi]))
    with pytest.raises(ValueError, match="wi: contains non-finite"):
        bsdf_mueller(plugin, wi * np.nan, wi)
    with pytest.raises(ValueError, match="frame_in: column z must be −wi"):
        bsdf_mueller(plugin, wi, wi, np.asarray(duff_frame(wi)))  # z = +wi: wrong
    with pytest.raises(ValueError, match="frame_out: frames must be orthonormal"):
        bsdf_mueller(plugin, wi, wi, None, 2 * np.asarray(duff_frame(wi)))
    with pytest.raises(ValueError, match="wavelength"):
        bsdf_mueller(plugin, wi, wi, wavelength=100.0)
    with pytest.raises(ValueError, match="lobe"):
        delta_bsdf_mueller({"type": "dielectric"}, wi)
    with pytest.raises(ValueError, match="bsdf"):
        bsdf_mueller({"int_ior": 1.5, "ext_ior": 1.0}, wi, wi)
    below = np.array([[0.0, 0.6, -0.8]])
    assert not bsdf_mueller(plugin, below, wi)[0].any()  # one-sided BSDF: zero, no error
    fi, fo = mitsuba_frames(wi, wi)
    np.testing.assert_allclose(fi[0, :, 2], -wi[0])
