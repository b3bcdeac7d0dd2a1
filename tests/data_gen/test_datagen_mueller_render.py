"""Mitsuba side of the tabulated-pBRDF render (data_gen.mueller_render): the envmap bitmap's
orientation and texel placement, the isotropic shortcut of bsdf_mueller, and a tiny sphere
render against the exact quadrature within Mitsuba's noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

pytestmark = [pytest.mark.mitsuba, pytest.mark.slow]

from data_gen import mueller_render as dm  # noqa: E402
from data_gen.mueller import bsdf_mueller  # noqa: E402
from nesp_s2l2.experiments import mueller_render as mr  # noqa: E402
from nesp_s2l2.frames import theta_phi_frame  # noqa: E402


def _env(fn):
    def env(d, f):
        s = torch.zeros(d.shape[0], 4, dtype=torch.float64)
        s[:, 0] = fn(d)
        return s

    return env


def _direct(view: mr.SphereView, env, res: int) -> tuple[np.ndarray, np.ndarray]:
    """Mitsuba's direct view of the envmap and the pixel averages of ``env`` (s0)."""
    scene = dm.scene_dict(view, dm.mitsuba_env_bitmap(env, res), 512, show_sphere=False)
    seen = dm.render_mitsuba(scene, seed=3)[..., 0]
    d, f = view.rays()
    expected = env(d.reshape(-1, 3), f.reshape(-1, 3, 3))[:, 0].reshape(d.shape[:3]).mean(-1)
    return seen, expected.numpy()


def test_envmap_orientation_and_texel_rows_match_mitsuba():
    """The bitmap (rows on θ = iπ/(H−1), columns centred, Rx(90°)) makes Mitsuba's envmap
    show env(d) along world direction d: a function linear in θ is interpolated exactly by
    Mitsuba, so rows placed at pixel centres (θ = (i+½)π/H), a y-up or flipped map, or a
    wrong scale (spectral white point) fail; an azimuthal one catches mirrored or shifted
    columns. Spectral sampling leaves ~1 % noise per pixel, so the mean deviation (bias) and
    the RMS deviation (pattern) are tested."""
    view = mr.SphereView(
        width=12, height=12, fov_deg=70, eye=(0, 0, 0), target=(1.0, 0.3, 0.45), supersample=4
    )
    polar = _env(lambda d: 1 + torch.arccos(d[:, 2].clamp(-1, 1)) / math.pi)
    azimuthal = _env(lambda d: 1.5 + 0.5 * (d[:, 0] * math.cos(2.0) + d[:, 1] * math.sin(2.0)))
    for env, res in ((polar, 16), (azimuthal, 64)):
        seen, expected = _direct(view, env, res)
        assert np.ptp(expected) > 0.1  # the view spans a real variation
        assert abs(float(np.mean(seen - expected))) < 3e-3
        assert float(np.sqrt(np.mean(np.square(seen - expected)))) < 1.5e-2


def test_isotropic_shortcut_equals_bsdf_mueller():
    rng = np.random.default_rng(1)
    v = rng.normal(size=(2, 300, 3))
    v[..., 2] = np.abs(v[..., 2])
    wi, wo = v / np.linalg.norm(v, axis=-1, keepdims=True)
    f_in, f_out = theta_phi_frame(-wi), theta_phi_frame(wo)
    m_ref = bsdf_mueller(dm.BSDF, wi, wo, f_in, f_out)[0]
    args = [torch.from_numpy(x) for x in (wi, wo, f_in, f_out)]
    m_iso = dm.isotropic_mueller()(*args).numpy()
    assert np.abs(m_ref[:, 1:3, 1:3]).max() > 0.05  # polarizing pairs included
    np.testing.assert_allclose(m_iso, m_ref, atol=2e-6)


def test_tiny_sphere_render_matches_exact_quadrature_within_noise():
    """pplastic sphere under the unpolarized sky: Mitsuba's stokes integrator (two seeds) vs
    the exact per-pair quadrature, s0 and (s1, s2) in the camera frame; the deviation from
    seed 1 is no larger than seed 2's (kills a flipped camera frame, incident frames with
    z = +ω_i, a missing cosine, a mismatched envmap)."""
    view = mr.SphereView(width=12, height=12, supersample=1)
    env = mr.rayleigh_env(polarized=False)
    scene = dm.scene_dict(view, dm.mitsuba_env_bitmap(env, 128), 512)
    m1, m2 = (dm.render_mitsuba(scene, seed=s) for s in (1, 2))
    quad = mr.EnvQuadrature.equirect(16, [env])
    exact = mr.render_sphere(view, quad, mr.exact_transport(dm.exact_mueller()))[0].numpy()
    mask = view.interior_mask().numpy()
    for comp in (slice(0, 1), slice(1, 3)):
        dev = np.sqrt(np.mean(np.square(exact[mask][:, comp] - m1[mask][:, comp])))
        floor = np.sqrt(np.mean(np.square(m2[mask][:, comp] - m1[mask][:, comp])))
        signal = np.sqrt(np.mean(np.square(exact[mask][:, comp])))
        assert dev <= floor, (comp, dev, floor)
        assert floor < 0.3 * signal, (comp, floor, signal)  # the check has power
