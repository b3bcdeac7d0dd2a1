"""Polarimetric heads: shapes, physical validity, frame bookkeeping, and fiberwise linearity
of compositing (S2L2 space vs Stokes space)."""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.fields.heads import HEAD_NAMES, build_head
from nesp_s2l2.frames import camera_frame, duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.s2l2 import from_s2l2, to_s2l2

G = torch.Generator().manual_seed(0)


def _dirs(n: int) -> torch.Tensor:
    return torch.nn.functional.normalize(
        torch.randn(n, 3, generator=G, dtype=torch.float64), dim=-1
    )


def _camera_frames(z: torch.Tensor) -> torch.Tensor:
    """Mitsuba camera frames for propagation z (ray d = −z) with random up vectors."""
    up = torch.nn.functional.normalize(torch.randn(z.shape, generator=G, dtype=z.dtype), dim=-1)
    return camera_frame(-z, up)


@pytest.mark.parametrize("name", HEAD_NAMES)
def test_shapes_and_num_outputs(name):
    head = build_head(name, channels=3)
    per = 12 if name == "s2l2" else 4
    assert head.num_outputs == per * 3
    z = _dirs(7)
    raw = torch.randn(7, head.num_outputs, generator=G, dtype=torch.float64)
    lin = head.linear(raw, z)
    assert lin.shape == (7, head.num_outputs)
    out = head.to_camera(lin, z, _camera_frames(z))
    assert out.shape == (7, 3, 4)
    with pytest.raises(ValueError, match="expects"):
        head.linear(raw[:, :5], z)


def test_unknown_head_name_is_an_error():
    with pytest.raises(ValueError, match="unknown name 'duf'"):
        build_head("duf")


@pytest.mark.parametrize("name", HEAD_NAMES)
def test_outputs_are_physically_valid_before_and_after_compositing(name):
    head = build_head(name, channels=2)
    n, s = 200, 6
    z = _dirs(n)
    raw = 5 * torch.randn(n, s, head.num_outputs, generator=G, dtype=torch.float64)
    lin = head.linear(raw, z[:, None].expand(n, s, 3))
    w = torch.rand(n, s, 1, generator=G, dtype=torch.float64)
    for quantity in (lin[:, 0], (w * lin).sum(1)):
        stokes = head.to_camera(quantity, z, _camera_frames(z))
        s0 = stokes[..., 0]
        pol = stokes[..., 1:].norm(dim=-1)
        assert bool((s0 >= 0).all())
        assert bool((pol <= s0 * (1 + 1e-9) + 1e-12).all())


@pytest.mark.parametrize(
    "name,field",
    [("duff", duff_frame), ("duff_linear", duff_frame), ("theta_phi", theta_phi_frame)],
)
def test_world_frame_heads_rotated_back_equal_their_prediction(name, field):
    head = build_head(name, channels=3)
    z = _dirs(100)
    raw = torch.randn(100, head.num_outputs, generator=G, dtype=torch.float64)
    predicted = head.linear(raw, z).unflatten(-1, (3, 4))  # Stokes in the world frame field
    cam = _camera_frames(z)
    out = head.to_camera(head.linear(raw, z), z, cam)
    back = rotate_stokes(out, cam[:, None], field(z)[:, None])
    torch.testing.assert_close(back, predicted)
    # s0 and the polarized magnitude do not depend on the frame.
    torch.testing.assert_close(out[..., 0], predicted[..., 0])
    torch.testing.assert_close(out[..., 1:].norm(dim=-1), predicted[..., 1:].norm(dim=-1))


def test_duff_angle_head_decodes_dop_chi_psi():
    head = build_head("duff", channels=1)
    # raw: softplus^-1(2) for s0, 0 → DoP 1/2, χ 0, ψ π/2 → s1 = −s0·DoP, s2 = 0.
    raw = torch.tensor([[float(torch.log(torch.expm1(torch.tensor(2.0)))), 0.0, 0.0, 0.0]])
    s = head.linear(raw, torch.tensor([[0.0, 0.6, 0.8]]))
    torch.testing.assert_close(s, torch.tensor([[2.0, -1.0, 0.0, 0.0]]), atol=1e-6, rtol=0)


def test_s2l2_head_is_frame_free():
    # The same composited S2L2 vector read in two camera frames of one ray gives the same
    # physical Stokes vector: the two outputs are related by the Stokes rotation rule.
    head = build_head("s2l2", channels=3)
    z = _dirs(50)
    lin = head.linear(torch.randn(50, 36, generator=G, dtype=torch.float64))
    f1, f2 = _camera_frames(z), _camera_frames(z)
    a = head.to_camera(lin, z, f1)
    b = head.to_camera(lin, z, f2)
    torch.testing.assert_close(rotate_stokes(a, f1[:, None], f2[:, None]), b)


def test_compositing_in_s2l2_space_equals_compositing_stokes():
    # Fiberwise linearity: for samples of one ray (one direction), Σ w_i S2L2(s_i) read back
    # with S2L2Inv equals Σ w_i s_i, in any frame of that direction.
    n, s = 64, 9
    z = _dirs(n)
    frames = _camera_frames(z)
    s0 = torch.rand(n, s, generator=G, dtype=torch.float64) + 0.1
    pol = torch.randn(n, s, 3, generator=G, dtype=torch.float64)
    pol = pol / pol.norm(dim=-1, keepdim=True) * s0[..., None] * torch.rand(n, s, 1, generator=G)
    stokes = torch.cat((s0[..., None], pol), -1)  # (n, s, 4) valid Stokes in `frames`
    w = torch.rand(n, s, generator=G, dtype=torch.float64)
    r = to_s2l2(stokes, frames[:, None])
    via_s2l2 = from_s2l2((w[..., None] * r).sum(1), frames)
    direct = (w[..., None] * stokes).sum(1)
    torch.testing.assert_close(via_s2l2, direct)
    # The head path: composite head.linear outputs, then to_camera == composite to_camera.
    head = build_head("s2l2", channels=1)
    raw = torch.randn(n, s, 12, generator=G, dtype=torch.float64)
    lin = head.linear(raw)
    composite_then_read = head.to_camera((w[..., None] * lin).sum(1), z, frames)
    read_then_composite = (
        w[..., None, None]
        * head.to_camera(lin, z[:, None].expand(n, s, 3), frames[:, None].expand(n, s, 3, 3))
    ).sum(1)
    torch.testing.assert_close(composite_then_read, read_then_composite)


def _softplus_inverse(y: torch.Tensor) -> torch.Tensor:
    return torch.log(torch.expm1(y))


def test_s2l2_head_reaches_the_dop_bound_exactly():
    """Raw polarized part along S2L2 of a fully polarized state, with length λ: the output's
    DoP is λ/sqrt(1 + λ²) in every camera frame — → 1 at the bound, never above it. Random
    raw outputs never get near the bound (S2L2Inv keeps only part of a random 11-vector)."""
    n = 64
    z = _dirs(n)
    frames = _camera_frames(z)
    pol = torch.nn.functional.normalize(torch.randn(n, 3, generator=G, dtype=torch.float64), dim=-1)
    s0 = 0.2 + torch.rand(n, 1, generator=G, dtype=torch.float64)
    r = to_s2l2(torch.cat((torch.ones(n, 1, dtype=torch.float64), pol), -1), frames)
    direction = r[:, 1:] / r[:, 1:].norm(dim=-1, keepdim=True)  # unit: |r1..r11| = DoP = 1
    head = build_head("s2l2", channels=1)
    for lam in (0.5, 1.0, 3.0, 1e4):
        raw = torch.cat((_softplus_inverse(s0), lam * direction), -1)
        out = head.to_camera(head.linear(raw), z, frames)[:, 0]
        torch.testing.assert_close(out[:, 0], s0[:, 0])
        dop = out[:, 1:].norm(dim=-1) / out[:, 0]
        torch.testing.assert_close(dop, torch.full_like(dop, lam / (1 + lam * lam) ** 0.5))
        # ... and the polarization state is the one put in (in the camera frame)
        torch.testing.assert_close(out[:, 1:] / out[:, 1:].norm(dim=-1, keepdim=True), pol)
    assert float(dop.max()) <= 1.0 + 1e-12 and float(dop.min()) > 1 - 1e-8


@pytest.mark.parametrize("name", ["duff", "theta_phi", "duff_linear"])
def test_world_frame_heads_dop_closed_form(name):
    """DoP of the angle heads is sigmoid(a1) whatever χ and ψ; of duff_linear
    |v|/sqrt(1 + |v|²). Both reach 1 only in the limit."""
    head = build_head(name, channels=2)
    z = _dirs(50)
    raw = 3 * torch.randn(50, head.num_outputs, generator=G, dtype=torch.float64)
    raw[:5, 1::4] = 1e4  # at the bound
    out = head.to_camera(head.linear(raw, z), z, _camera_frames(z))
    dop = out[..., 1:].norm(dim=-1) / out[..., 0]
    a = raw.unflatten(-1, (2, 4))
    if name == "duff_linear":
        v = a[..., 1:].norm(dim=-1)
        expected = v / (1 + v * v).sqrt()
    else:
        expected = torch.sigmoid(a[..., 1])
    torch.testing.assert_close(out[..., 0], torch.nn.functional.softplus(a[..., 0]))
    torch.testing.assert_close(dop, expected)
    assert float(dop.max()) <= 1.0 + 1e-12 and float(dop[:5].min()) > 1 - 1e-8


def test_bounded_stokes_backward_matches_autograd_of_the_formula():
    """The hand-written backward of the bounded map (S2L2 / duff_linear heads) against
    torch.autograd of the plain formula, and its finite-difference Jacobian (float64)."""
    from torch.nn import functional as F

    from nesp_s2l2.fields.heads import _bounded_stokes

    g = torch.Generator().manual_seed(3)
    a = (3 * torch.randn(7, 3, 12, generator=g, dtype=torch.float64)).requires_grad_()
    s0 = F.softplus(a[..., :1])
    v = a[..., 1:]
    ref = torch.cat((s0, s0 * v / torch.sqrt(1 + (v * v).sum(-1, keepdim=True))), -1)
    out = _bounded_stokes(a)
    torch.testing.assert_close(out, ref)
    w = torch.randn(out.shape, generator=g, dtype=torch.float64)
    (g_ref,) = torch.autograd.grad((ref * w).sum(), a)
    (g_new,) = torch.autograd.grad((out * w).sum(), a)
    torch.testing.assert_close(g_new, g_ref)
    assert torch.autograd.gradcheck(_bounded_stokes, (a[:2].detach().requires_grad_(),))
    assert bool((out[..., 1:].norm(dim=-1) < out[..., 0]).all())


@pytest.mark.parametrize("name", HEAD_NAMES)
@pytest.mark.parametrize("channels", [1, pytest.param(3, marks=pytest.mark.slow)])
def test_fused_compositing_equals_the_head_map_then_accumulate(name, channels):
    """Every head's ``composite`` (fused passes with hand-written backward) against the plain
    chain it replaces: ``linear`` per sample, then the weighted per-ray sum written out here
    as a loop over rays (an independent oracle); values, the gradients of raw outputs and
    weights, and a finite-difference Jacobian (float64). Unsorted ray indices and a ray with
    no samples included, as the pipeline's appended background values give."""
    g = torch.Generator().manual_seed(5)
    head = build_head(name, channels)
    m, n = 40, 7
    raw = (2 * torch.randn(m, head.num_outputs, generator=g, dtype=torch.float64)).requires_grad_()
    w = torch.rand(m, generator=g, dtype=torch.float64).requires_grad_()
    ri = torch.randint(0, n - 1, (m,), generator=g)  # ray n-1 gets nothing
    z = _dirs(m)
    out = head.composite(raw, z, w, ri, n)
    lin = head.linear(raw, z)
    ref = torch.stack([(w[ri == r, None] * lin[ri == r]).sum(0) for r in range(n)])
    torch.testing.assert_close(out, ref)
    assert float(out[n - 1].detach().abs().max()) == 0.0
    up = torch.randn(out.shape, generator=g, dtype=torch.float64)
    got = torch.autograd.grad((out * up).sum(), (raw, w))
    want = torch.autograd.grad((ref * up).sum(), (raw, w))
    for a, b in zip(got, want, strict=True):
        torch.testing.assert_close(a, b)
    small = (raw[:6].detach().requires_grad_(), w[:6].detach().requires_grad_())
    assert torch.autograd.gradcheck(lambda r, ww: head.composite(r, z[:6], ww, ri[:6], n), small)


def test_fused_compositing_keeps_a_wavelength_axis_wavelength_major():
    """A spectral model's raw outputs ``(M, m, outputs)``: each wavelength slice is composited
    on its own and the slices come out in order."""
    g = torch.Generator().manual_seed(6)
    for name in HEAD_NAMES:
        head = build_head(name, 1)
        raw = torch.randn(30, 4, head.num_outputs, generator=g, dtype=torch.float64)
        w = torch.rand(30, generator=g, dtype=torch.float64)
        ri = torch.sort(torch.randint(0, 5, (30,), generator=g))[0]
        z = _dirs(30)
        out = head.composite(raw, z, w, ri, 5)
        k = head.num_linear
        for j in range(4):
            torch.testing.assert_close(
                out[:, j * k : (j + 1) * k], head.composite(raw[:, j], z, w, ri, 5)
            )
