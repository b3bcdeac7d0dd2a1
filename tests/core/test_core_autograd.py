"""Differentiability: gradcheck in float64, finite gradients at singular directions, and
float32 accuracy against float64."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from nesp_s2l2.frames import camera_frame, duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.s2l2 import S2L2Inv, from_s2l2, interpolate, s2l2_distance, to_s2l2
from tests.core.core_helpers import random_rotations, unit

f64 = torch.float64
GEN = torch.Generator().manual_seed(1234)


def _randn(*shape: int) -> torch.Tensor:
    return torch.randn(*shape, generator=GEN, dtype=f64)


def _directions(n: int) -> torch.Tensor:
    z = _randn(n, 3)
    return z / z.norm(dim=-1, keepdim=True)


def _gradcheck(fn, *inputs: torch.Tensor) -> None:
    inputs = tuple(t.detach().clone().requires_grad_(True) for t in inputs)
    assert torch.autograd.gradcheck(fn, inputs, eps=1e-6, atol=1e-7, rtol=1e-6)


@pytest.mark.slow
def test_gradcheck_to_and_from_s2l2_wrt_everything():
    s, r = _randn(5, 4), _randn(5, 12)
    frames = torch.from_numpy(random_rotations(np.random.default_rng(0), 5))
    # The maps are polynomials in the frame entries: check them as such (no validation,
    # since finite differences leave the rotation group).
    _gradcheck(lambda a, f: to_s2l2(a, f, validate=False), s, frames)
    _gradcheck(lambda a, f: from_s2l2(a, f, validate=False), r, frames)


@pytest.mark.slow
@pytest.mark.parametrize("field", [theta_phi_frame, duff_frame], ids=["theta_phi", "duff"])
def test_gradcheck_through_frame_fields(field):
    s, z, r = _randn(6, 4), _directions(6), _randn(6, 12)
    _gradcheck(lambda a, d: to_s2l2(a, field(d)), s, z)
    _gradcheck(lambda a, d: from_s2l2(a, field(d)), r, z)


@pytest.mark.slow
def test_gradcheck_rotate_stokes():
    s, z = _randn(6, 4), _directions(6)
    _gradcheck(lambda a, d: rotate_stokes(a, duff_frame(d), theta_phi_frame(d)), s, z)
    up = torch.tensor([0.0, 0.0, 1.0], dtype=f64)
    _gradcheck(lambda a, d: rotate_stokes(a, camera_frame(-d, up), duff_frame(d)), s, z)


@pytest.mark.slow
def test_gradcheck_interpolate():
    s, z, w, z_out = _randn(3, 4, 4), _directions(12).reshape(3, 4, 3), _randn(3, 4), _directions(4)
    for renorm in (False, True):
        _gradcheck(
            lambda a, d, ww, do, renorm=renorm: interpolate(
                a, duff_frame(d), ww, theta_phi_frame(do), renorm
            ),
            s,
            z,
            w,
            z_out,
        )


@pytest.mark.slow
def test_gradcheck_s2l2_distance():
    s, t, z1, z2 = _randn(5, 4), _randn(5, 4), _directions(5), _directions(5)
    _gradcheck(
        lambda a, b, d1, d2: s2l2_distance(a, duff_frame(d1), b, theta_phi_frame(d2)), s, t, z1, z2
    )


SINGULAR = {
    "+z": [0.0, 0.0, 1.0],
    "-z": [0.0, 0.0, -1.0],
    "duff plane 45°": [math.sqrt(0.5), math.sqrt(0.5), 0.0],
    "duff plane +x": [1.0, 0.0, 0.0],
    "duff plane -y": [0.0, -1.0, 0.0],
}


@pytest.mark.parametrize("direction", list(SINGULAR.values()), ids=list(SINGULAR))
@pytest.mark.parametrize("field", [theta_phi_frame, duff_frame], ids=["theta_phi", "duff"])
def test_gradients_finite_at_singular_directions(direction, field):
    z = torch.tensor(direction, dtype=f64, requires_grad=True)
    s = torch.tensor([1.0, 0.3, -0.7, 0.1], dtype=f64, requires_grad=True)
    r = torch.linspace(-1, 1, 12, dtype=f64, requires_grad=True)
    frame = field(z)
    loss = (
        to_s2l2(s, frame).square().sum()
        + from_s2l2(r, frame).square().sum()
        + rotate_stokes(s, frame, frame).sum()
        + s2l2_distance(s, frame, s * 0.5, field(z.detach()))
    )
    loss.backward()
    for t in (z, s, r):
        assert torch.isfinite(t.grad).all(), t.grad


def test_gradients_finite_at_zero_distance_and_identical_rays():
    z = torch.tensor([0.0, 0.0, 1.0], dtype=f64, requires_grad=True)
    s = torch.tensor([1.0, 0.5, 0.2, 0.0], dtype=f64, requires_grad=True)
    d = s2l2_distance(s, theta_phi_frame(z), s, theta_phi_frame(z))
    assert float(d.detach()) == 0.0
    d.backward()
    assert torch.isfinite(z.grad).all() and torch.isfinite(s.grad).all()
    # Renormalized interpolation of two antipodal rays: λ = 0, finite (safe division).
    zz = torch.tensor([[0.0, 0, 1], [0, 0, -1]], dtype=f64, requires_grad=True)
    w = torch.tensor([0.5, 0.5], dtype=f64, requires_grad=True)
    out = interpolate(s.expand(2, 4), duff_frame(zz), w, torch.eye(3, dtype=f64), True)
    out.sum().backward()
    assert torch.isfinite(zz.grad).all() and torch.isfinite(w.grad).all()


@pytest.mark.slow
def test_s2l2inv_layer_backprop():
    layer = S2L2Inv()
    r = _randn(8, 3, 12).requires_grad_(True)
    z = _directions(8)
    frames = duff_frame(z)[:, None]  # (8, 1, 3, 3) broadcast over 3 colour channels
    out = layer(r, frames)
    assert out.shape == (8, 3, 4)
    torch.testing.assert_close(out, from_s2l2(r, frames))
    out.square().sum().backward()
    assert r.grad is not None and torch.isfinite(r.grad).all()
    assert list(layer.parameters()) == []
    assert "validate=False" in repr(layer)


def test_float32_error_bounds():
    """float32 results are within a few ulps (×|s|) of float64, also near singular rays."""
    rng = np.random.default_rng(5)
    n = 4000
    z = unit(rng.normal(size=(n, 3)))
    z[:8] = unit(np.array(list(SINGULAR.values()) + [[1e-7, 0, 1], [0, 1, 1e-7], [1, 1, -1e-7]]))
    s = rng.normal(size=(n, 4))
    t = rng.normal(size=(n, 4))
    eps32 = float(np.finfo(np.float32).eps)
    scale = np.abs(s).max()

    def both(fn):
        a = fn(lambda x: torch.tensor(x, dtype=torch.float32))
        b = fn(lambda x: torch.tensor(x, dtype=torch.float64))
        assert a.dtype == torch.float32 and b.dtype == torch.float64
        return float((a.double() - b).abs().max())

    assert both(lambda c: to_s2l2(c(s), duff_frame(c(z)))) < 16 * eps32 * scale
    assert (
        both(lambda c: from_s2l2(to_s2l2(c(s), duff_frame(c(z))), duff_frame(c(z))))
        < 32 * eps32 * scale
    )
    assert (
        both(lambda c: rotate_stokes(c(s), duff_frame(c(z)), theta_phi_frame(c(z))))
        < 16 * eps32 * scale
    )
    assert (
        both(lambda c: s2l2_distance(c(s), duff_frame(c(z)), c(t), theta_phi_frame(c(z))))
        < 64 * eps32 * scale
    )
    zz = np.stack([z, np.roll(z, 1, axis=0)])
    interp = lambda c: interpolate(  # noqa: E731
        c(np.stack([s, t])), duff_frame(c(zz)), c(np.full((2, n), 0.5)), theta_phi_frame(c(z)), True
    )
    assert both(interp) < 1e-4 * scale  # ÷ λ amplifies errors for nearly antipodal pairs
