"""Spin-weighted spherical harmonics (our torch code) against the ``spherical`` oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from nesp_s2l2.envmap import grid, pixel_solid_angles, psh, resample, sky_map
from nesp_s2l2.frames import theta_phi_frame
from nesp_s2l2.s2l2 import spin2_harmonics
from tests.core.core_helpers import import_oracle

spherical = import_oracle("spherical")
quaternionic = import_oracle("quaternionic")


def _random_frames(n: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    q, r = torch.linalg.qr(torch.randn(n, 3, 3, generator=g, dtype=torch.float64))
    q = q * torch.sign(torch.diagonal(r, dim1=-2, dim2=-1))[:, None, :]
    det = torch.linalg.det(q)
    q[:, :, 2] *= det[:, None]  # make right-handed
    return q


@pytest.mark.parametrize("spin", [0, 2])
def test_harmonics_match_spherical(spin: int) -> None:
    order = 24
    frames = _random_frames(40)
    wigner = spherical.Wigner(order)
    ref = np.stack(
        [wigner.sYlm(spin, quaternionic.array.from_rotation_matrix(f.numpy())) for f in frames]
    )
    re, im = psh.spin_weighted_harmonics(spin, order, frames)
    np.testing.assert_allclose(re.numpy() + 1j * im.numpy(), ref, atol=1e-12)


def test_degree_two_matches_the_s2l2_closed_form() -> None:
    frames = _random_frames(50, seed=3)
    re, im = psh.spin_weighted_harmonics(2, 2, frames)
    ref_re, ref_im = spin2_harmonics(frames)
    k = math.sqrt(5 / (4 * math.pi))
    torch.testing.assert_close(re[:, 4:9], k * ref_re, atol=1e-13, rtol=0)
    torch.testing.assert_close(im[:, 4:9], k * ref_im, atol=1e-13, rtol=0)
    assert float(re[:, :4].abs().max()) == 0.0  # l < 2 vanish for spin 2


def test_poles_are_finite_and_consistent_with_theta_phi_frame() -> None:
    z = torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]], dtype=torch.float64)
    frames = theta_phi_frame(z)
    re, im = psh.spin_weighted_harmonics(2, 6, frames)
    assert bool(torch.isfinite(re).all() and torch.isfinite(im).all())
    wigner = spherical.Wigner(6)
    for f, r, i in zip(frames, re, im, strict=True):
        ref = wigner.sYlm(2, quaternionic.array.from_rotation_matrix(f.numpy()))
        np.testing.assert_allclose(r.numpy() + 1j * i.numpy(), ref, atol=1e-12)


def test_spin2_orthonormal_under_quadrature() -> None:
    """∫ ₂Y_lm conj(₂Y_l'm') dΩ = δ over a fine equirect grid (in its own frames)."""
    order, res = 6, 96
    _, frames = grid("equirect", res)
    w = pixel_solid_angles("equirect", res).reshape(-1)
    re, im = psh.spin_weighted_harmonics(2, order, frames.reshape(-1, 3, 3))
    y = torch.complex(re, im)[:, 4:]  # l >= 2
    gram = (y.conj().T * w.to(y.dtype)) @ y
    eye = torch.eye(gram.shape[0], dtype=gram.dtype)
    assert float((gram - eye).abs().max()) < 2e-3


@pytest.mark.slow
def test_projection_of_a_band_limited_field_round_trips() -> None:
    """The Rayleigh sky is band-limited (l <= 2): PSH at L = 4 reproduces it."""
    src = sky_map("equirect", 96)
    out = resample(src, "equirect", "cubemap", 8, "psh", order=4)
    exact = sky_map("cubemap", 8)
    assert float((out - exact).abs().max()) < 2e-3
    # Coefficients above l = 2 are (quadrature-)zero.
    _, frames = grid("equirect", 96)
    coef = psh.project(
        src.reshape(-1, 3, 4),
        frames.reshape(-1, 3, 3),
        pixel_solid_angles("equirect", 96).reshape(-1),
        4,
    )
    assert float(coef[:, :, 9:].abs().max()) < 5e-3 * float(coef.abs().max())


def test_bad_spin_or_order() -> None:
    with pytest.raises(ValueError, match="spin"):
        psh.spin_weighted_harmonics(1, 3, _random_frames(2))
    with pytest.raises(ValueError, match="order"):
        psh.spin_weighted_harmonics(0, -1, _random_frames(2))
