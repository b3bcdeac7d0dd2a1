"""Resampling physics: the paper's Fig. 9 top-row check, the Rayleigh sky, seams."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nesp_s2l2.envmap import (
    PerspectiveCamera,
    grid,
    polarizer_intensity,
    resample,
    sky_map,
)
from nesp_s2l2.envmap.analysis import seam_step_ratio
from nesp_s2l2.envmap.sampling import bilinear_neighbours
from nesp_s2l2.envmap.sources import uniform_up_cube
from nesp_s2l2.experiments.envmap.fig9 import top_row
from nesp_s2l2.s2l2 import interpolate


def _top_row(cube, method: str, **kw) -> tuple[np.ndarray, float]:
    """Norm of (s1, s2) along the equirect top row ``(W, C)`` and its turns around 0."""
    return top_row(np.asarray(resample(np.asarray(cube), "cubemap", "equirect", 128, method, **kw)))


def _check_top_row(cube) -> None:
    expected = np.array([4.0, 4.0, 5.0])
    norm, turns = _top_row(cube, "s2l2")
    assert abs(round(turns)) == 2 and abs(turns - round(turns)) < 1e-6
    np.testing.assert_allclose(norm, np.broadcast_to(expected, norm.shape), atol=2e-3)
    assert bool((norm < expected + 1e-6).all())  # S2L2 averaging only shrinks (paper: 3.999)
    norm, turns = _top_row(cube, "s2l2_renorm")
    assert abs(round(turns)) == 2
    np.testing.assert_allclose(norm, np.broadcast_to(expected, norm.shape), atol=1e-3)
    norm, _ = _top_row(cube, "frame")  # θφ-frame interpolation (the destination's field)
    assert bool((norm.mean(0) < 0.3 * expected).all())
    assert bool((norm.min(0) < 0.05 * expected).all())


@pytest.mark.slow
def test_fig9_top_row_on_sponza(sponza: np.ndarray) -> None:
    # The light source: the up face's centre pixels.
    centre = sponza[0, 31:33, 31:33]
    np.testing.assert_allclose(centre[..., 0], np.broadcast_to([4.0, 4.0, 5.0], (2, 2, 3)))
    np.testing.assert_allclose(
        centre[..., 1], np.broadcast_to([-4, -4, -5.0], (2, 2, 3)), atol=1e-5
    )
    _check_top_row(sponza)


@pytest.mark.slow
def test_fig9_top_row_on_synthetic_cube() -> None:
    _check_top_row(uniform_up_cube(64))


@pytest.mark.slow
@pytest.mark.parametrize(
    "src_fmt,src_res,dst_fmt,dst_res",
    [("cubemap", 48, "equirect", 64), ("equirect", 64, "cubemap", 32)],
)
def test_rayleigh_sky_resampled_against_exact(src_fmt, src_res, dst_fmt, dst_res) -> None:
    src = sky_map(src_fmt, src_res)
    exact = sky_map(dst_fmt, dst_res)
    errors = {}
    for method in ("s2l2", "s2l2_renorm", "frame"):
        out = resample(src, src_fmt, dst_fmt, dst_res, method)
        errors[method] = float((out - exact)[..., 1:3].pow(2).mean().sqrt())
        if method != "frame":
            assert float((out - exact).abs().max()) < 3e-3, method
            assert float((out - exact)[..., 0].abs().max()) < 3e-3
    # The frame-free methods beat the conventional one by a large factor.
    assert errors["frame"] > 10 * errors["s2l2"], errors
    assert errors["s2l2_renorm"] <= errors["s2l2"] * 1.05, errors


@pytest.mark.slow
def test_rayleigh_sky_error_is_second_order() -> None:
    exact = sky_map("equirect", 48)
    errs = []
    for res in (16, 32, 64):
        out = resample(sky_map("cubemap", res), "cubemap", "equirect", 48, "s2l2_renorm")
        errs.append(float((out - exact).abs().max()))
    assert errs[0] / errs[1] > 3 and errs[1] / errs[2] > 3, errs


@pytest.mark.slow
def test_polarizer_intensity_fig9c() -> None:
    src = sky_map("cubemap", 48)
    exact = polarizer_intensity(sky_map("equirect", 64))
    rmse = {}
    for method in ("frame", "s2l2", "s2l2_renorm"):
        out = resample(src, "cubemap", "equirect", 64, method)
        rmse[method] = float((polarizer_intensity(out) - exact).pow(2).mean().sqrt())
    assert rmse["s2l2"] < rmse["frame"] / 10 and rmse["s2l2_renorm"] < rmse["frame"] / 10


def test_same_grid_is_identity() -> None:
    src = sky_map("cubemap", 8) + 0.1 * torch.randn(6, 8, 8, 3, 4, dtype=torch.float64)
    for method in ("frame", "s2l2", "s2l2_renorm"):
        out = resample(src, "cubemap", "cubemap", 8, method)
        torch.testing.assert_close(out, src, atol=1e-12, rtol=0)
    eq = sky_map("equirect", 8)
    torch.testing.assert_close(resample(eq, "equirect", "equirect", 8, "s2l2"), eq)


def test_s2l2_method_matches_core_interpolate() -> None:
    """Precomputed-payload gathering equals nesp_s2l2.s2l2.interpolate on the neighbours."""
    g = torch.Generator().manual_seed(0)
    src = torch.randn(6, 6, 6, 2, 4, generator=g, dtype=torch.float64)
    _, src_frames = grid("cubemap", 6)
    dirs, dst_frames = grid("equirect", 10)
    idx, w = bilinear_neighbours("cubemap", 6, dirs.reshape(-1, 3))
    flat = src.reshape(-1, 2, 4)
    fr = src_frames.reshape(-1, 3, 3)
    for renorm, method in ((False, "s2l2"), (True, "s2l2_renorm")):
        ref = interpolate(
            flat[idx].permute(1, 0, 2, 3),
            fr[idx].permute(1, 0, 2, 3)[:, :, None],
            w.T[:, :, None],
            dst_frames.reshape(-1, 1, 3, 3),
            renormalize=renorm,
        )
        out = resample(src, "cubemap", "equirect", 10, method)
        torch.testing.assert_close(out.reshape(-1, 2, 4), ref, atol=1e-12, rtol=0)


def test_frame_field_options_agree_where_fields_agree() -> None:
    """θφ field with an equirect destination is the 'dst' field; all fields give s0 alike."""
    src = sky_map("cubemap", 16)
    a = resample(src, "cubemap", "equirect", 16, "frame")
    b = resample(src, "cubemap", "equirect", 16, "frame", frame_field="theta_phi")
    torch.testing.assert_close(a, b)
    c = resample(src, "cubemap", "equirect", 16, "frame", frame_field="src")
    d = resample(src, "cubemap", "equirect", 16, "frame", frame_field="duff")
    torch.testing.assert_close(a[..., 0], c[..., 0])
    torch.testing.assert_close(a[..., 0], d[..., 0])
    assert float((a - c)[..., 1:3].abs().max()) > 1e-3  # the fields really differ


def test_perspective_destination_against_exact_sky() -> None:
    cam = PerspectiveCamera(
        forward=(0.3, -1.0, 0.4), up=(0.0, 0.0, 1.0), fov_deg=70, width=24, height=16
    )
    src = sky_map("equirect", 96)
    out = resample(src, "equirect", cam, None, "s2l2_renorm")
    assert out.shape == (16, 24, 3, 4)
    assert float((out - sky_map(cam)).abs().max()) < 2e-3
    # The conventional method in the camera's field: finite even though an odd cube has a
    # pixel exactly along the camera's up vector (where that field is undefined).
    frame = resample(sky_map("cubemap", 5), "cubemap", cam, None, "frame")
    assert bool(torch.isfinite(frame).all())


def test_psh_method_and_numpy_round_trip() -> None:
    src = sky_map("cubemap", 32).numpy().astype(np.float32)
    out = resample(src, "cubemap", "equirect", 16, "psh", order=4)
    assert isinstance(out, np.ndarray) and out.dtype == np.float32 and out.shape == (16, 32, 3, 4)
    assert float(np.abs(out - sky_map("equirect", 16).numpy()).max()) < 5e-3
    single = resample(src[..., 0, :], "cubemap", "equirect", 16, "s2l2")
    assert single.shape == (16, 32, 4)


def test_bad_arguments_raise_clear_errors() -> None:
    src = sky_map("cubemap", 4)
    with pytest.raises(ValueError, match="method"):
        resample(src, "cubemap", "equirect", 4, "nearest")
    with pytest.raises(ValueError, match="frame_field"):
        resample(src, "cubemap", "equirect", 4, "frame", frame_field="camera")
    with pytest.raises(ValueError, match="frame_field"):
        resample(src, "cubemap", "equirect", 4, "s2l2", frame_field="src")
    with pytest.raises(ValueError, match="order"):
        resample(src, "cubemap", "equirect", 4, "psh")
    with pytest.raises(ValueError, match="order"):
        resample(src, "cubemap", "equirect", 4, "s2l2", order=3)
    with pytest.raises(ValueError, match="grid shape"):
        resample(src[:5], "cubemap", "equirect", 4, "s2l2")
    with pytest.raises(ValueError, match="dst_res"):
        resample(src, "cubemap", "equirect", None, "s2l2")
    with pytest.raises(ValueError, match="dst_fmt"):
        resample(src, "cubemap", "mollweide", 4, "s2l2")
    with pytest.raises(ValueError, match="non-finite"):
        resample(src * float("nan"), "cubemap", "equirect", 4, "s2l2")


@pytest.mark.slow
def test_sponza_seams_s2l2_continuous_raw_stokes_jump(sponza: np.ndarray) -> None:
    ratio = seam_step_ratio(sponza)
    assert ratio["s0"] < 2.5  # s0 is continuous (the scene has a few real edges at seams)
    assert ratio["r"] < 1.5 and ratio["s12_s2l2"] < 1.5  # S2L2 continuous
    assert ratio["s12"] > 5.0  # raw per-face Stokes parameters jump
    # Wrong readers (faces upside down, or transposed) break s0 continuity. (Sponza is
    # mirror-symmetric, so left/right mix-ups do not show in s0.)
    for wrong in (sponza[:, ::-1], sponza.transpose(0, 2, 1, 3, 4)):
        assert seam_step_ratio(np.ascontiguousarray(wrong))["s0"] > 5 * ratio["s0"]


def test_synthetic_sky_seams() -> None:
    ratio = seam_step_ratio(sky_map("cubemap", 32))
    assert 0.5 < ratio["s0"] < 1.5 and 0.5 < ratio["r"] < 1.5
    assert ratio["s12"] > 10
