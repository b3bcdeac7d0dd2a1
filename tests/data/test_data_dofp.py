"""DoFP raw mosaics → camera-frame Stokes (nesp_s2l2.data.dofp), against polanalyser and real
IMX250MZR data (tests/assets/dofp_samples/, MIT, see its README).

The angle convention is pinned twice: here on real sensor data (the polarization along the
outline of a fruit turns with the COUNTER-clockwise polar angle on screen, so polanalyser's
angles run from image right towards image up, like the Mitsuba camera frame's x → y), and in
tests/data_gen/test_datagen_capture.py against Mitsuba through the simulated sensor.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from nesp_s2l2.data import dofp
from nesp_s2l2.io.raw import read_raw, write_raw_png

ASSETS = Path(__file__).resolve().parents[1] / "assets" / "dofp_samples"


@pytest.fixture(name="pa")
def polanalyser_fixture():
    return pytest.importorskip("polanalyser", reason="needs the [dofp] extra (OpenCV)")


def _mosaic(stokes_rgb: np.ndarray, pattern: str, h: int, w: int) -> np.ndarray:
    """Noise-free I_θ of a uniform Stokes field, (C, 3) per colour, from the layout functions."""
    theta = dofp.polarizer_angles(pattern, h, w)
    colour = dofp.colour_filter(pattern, h, w)
    s = stokes_rgb[np.zeros((h, w), int) if colour is None else colour]  # (H, W, 3)
    return 0.5 * (s[..., 0] + s[..., 1] * np.cos(2 * theta) + s[..., 2] * np.sin(2 * theta))


@pytest.mark.parametrize("pattern", dofp.PATTERNS)
def test_layout_is_polanalysers(pa, pattern):
    """A uniform field written with our layout is read back exactly by polanalyser: catches a
    swapped 45/135 pair (s2 sign), a 0/90 swap (s1 sign) or a wrong Bayer / RGB order."""
    truth = np.array([[1.0, 0.30, -0.45], [0.8, -0.5, 0.2], [0.6, 0.1, 0.35]])  # R, G, B
    if pattern == "IMX250MZR":
        truth = truth[:1]
    raw = np.rint(_mosaic(truth, pattern, 16, 24) * 40000).astype(np.uint16)
    got = dofp.raw_to_stokes(raw, pattern).reshape(16, 24, -1, 3) / 40000
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, np.broadcast_to(truth, got.shape), atol=3e-5)


def _real_crops() -> dict[str, np.ndarray]:
    return {n: read_raw(ASSETS / f"{n}_crop64_IMX250MZR.png") for n in ("fruits", "camera")} | {
        "polarizer": read_raw(ASSETS / "polarizer_crop64_IMX250MZR.png")
    }


def test_real_crops_match_stored_polanalyser_reference(pa):
    reference = np.load(ASSETS / "polanalyser_reference.npz")
    for name, crop in _real_crops().items():
        assert crop.shape == (64, 64) and crop.dtype == np.uint8
        ours = dofp.raw_to_stokes(crop)
        expected = reference[name]
        assert ours.shape == expected.shape == (64, 64, 3)
        # float32 rounding of polanalyser's float64 values (<= 510)
        np.testing.assert_allclose(ours, expected, rtol=0, atol=510 * 2**-24)
        live = pa.calcStokes(pa.demosaicing(crop, pa.COLOR_PolarMono), np.deg2rad([0, 45, 90, 135]))
        np.testing.assert_allclose(ours, live, rtol=0, atol=510 * 2**-24)


def test_real_apple_outline_turns_counter_clockwise(pa):
    """Along the apple's lower outline (real IMX250MZR photo) the AoLP is tangential and turns
    WITH the counter-clockwise polar angle φ: AoLP = φ + 90° within 15° at every crop. Read
    as clockwise image angles (y down) the best fit AoLP = −φ + c misses by more than 40°."""
    ring = json.loads((ASSETS / "apple_ring.json").read_text())
    strip = read_raw(ASSETS / "apple_ring_IMX250MZR.png")
    size = ring["size"]
    phis, aolps = [], []
    for i, crop in enumerate(ring["crops"]):
        s = dofp.raw_to_stokes(strip[:, i * size : (i + 1) * size])[4:-4, 4:-4].mean((0, 1))
        assert math.hypot(s[1], s[2]) / s[0] > 0.15  # clearly polarized
        phis.append(math.radians(crop["phi_deg"]))
        aolps.append(0.5 * math.atan2(s[2], s[1]))
    phis, aolps = np.array(phis), np.array(aolps)

    def worst_residual_deg(sign: float) -> float:
        z = np.exp(2j * (aolps - sign * phis))
        c = np.angle(z.mean()) / 2
        return float(np.degrees(np.abs(np.angle(z * np.exp(-2j * c)) / 2)).max())

    assert worst_residual_deg(+1.0) < 15.0
    assert worst_residual_deg(-1.0) > 40.0
    tangential = np.exp(2j * (aolps - phis - math.pi / 2))
    assert abs(math.degrees(np.angle(tangential.mean()) / 2)) < 5.0


@pytest.mark.parametrize("pattern", dofp.PATTERNS)
@pytest.mark.parametrize("method", dofp.METHODS)
def test_mask_covers_the_demosaicing_support(pa, pattern, method):
    """One saturated raw pixel changes only output pixels the mask marks as unobserved; s3 is
    never observed; bilinear masks exactly its support square."""
    rng = np.random.default_rng(3)
    base = rng.integers(40, 200, (48, 48)).astype(np.uint8)
    clean = dofp.raw_to_stokes(base, pattern, method)
    assert dofp.observed_mask(base, pattern, method=method)[..., :3].all()
    for r0, c0 in [(20, 20), (21, 22), (23, 25), (22, 23)]:
        hit = base.copy()
        hit[r0, c0] = 255
        changed = np.abs(dofp.raw_to_stokes(hit, pattern, method) - clean).reshape(48, 48, -1)
        changed = changed.max(-1) > 0
        mask = dofp.observed_mask(hit, pattern, method=method)
        assert not mask[..., 3].any()
        unobserved = ~mask[..., 0].all(-1)  # (H, W)
        assert changed.any()
        assert not (changed & ~unobserved).any()
        if method == "bilinear":  # exactly the support square, no wider
            radius = dofp._SUPPORT_RADIUS[(pattern, method)]
            assert unobserved.sum() == (2 * radius + 1) ** 2


def test_float_and_integer_input_agree(pa):
    """Float mosaics go through polanalyser's 16-bit conversion: equal to the uint16 path up
    to that rounding. (8-bit mosaics are demosaiced in 8 bits by OpenCV: interpolated values
    are rounded to whole DN, up to 0.75 in s0 on this crop; that is polanalyser's output.)"""
    raw = read_raw(ASSETS / "fruits_crop64_IMX250MZR.png")
    wide = dofp.raw_to_stokes(raw.astype(np.uint16) * 256) / 256
    floats = dofp.raw_to_stokes(raw.astype(np.float64) / 255.0) * 255.0
    np.testing.assert_allclose(floats, wide, atol=255 * 2 / 65535)
    eight = dofp.raw_to_stokes(raw)
    assert 0 < np.abs(eight - wide).max() <= 1.0
    assert not dofp.raw_to_stokes(np.zeros((4, 4))).any()


def test_raw_file_scale_and_mask(tmp_path, pa):
    """A 12-bit capture stored MSB-aligned: unpolarized DN v reads back as s0 = 2 v / 4095 /
    exposure, s1 = s2 = s3 = 0; saturated pixels and s3 are masked."""
    values = np.full((8, 12), 1000, np.uint16)
    values[2, 3] = 4095
    write_raw_png(tmp_path / "raw.png", values, bits=12)
    stored = read_raw(tmp_path / "raw.png")
    assert stored.dtype == np.uint16 and (stored % 16 == 0).all()
    np.testing.assert_array_equal(stored >> 4, values)
    stokes, mask = dofp.raw_image_to_stokes(
        tmp_path / "raw.png", "IMX250MZR", white_level=4095 * 16, exposure=0.5
    )
    assert stokes.shape == mask.shape == (8, 12, 1, 4)
    far = stokes[6, 9, 0]
    np.testing.assert_allclose(far, [2 * 1000 / 4095 / 0.5, 0, 0, 0], atol=1e-6)
    assert not mask[..., 3].any()
    assert not mask[1:4, 2:5, 0, :3].any() and mask[5:, 6:, 0, :3].all()
    assert mask[..., :3].sum() == 3 * (8 * 12 - 9)


def test_bad_mosaics_are_named(tmp_path):
    with pytest.raises(ValueError, match=r"raw: a IMX250MZR mosaic needs .* 2 .* got 5x4"):
        dofp.raw_to_stokes(np.zeros((4, 5), np.uint8))
    with pytest.raises(ValueError, match="multiples of 4"):
        dofp.raw_to_stokes(np.zeros((6, 8), np.uint8), "IMX250MYR")
    with pytest.raises(ValueError, match="unknown DoFP sensor 'IMX999'"):
        dofp.raw_to_stokes(np.zeros((4, 4), np.uint8), "IMX999")
    with pytest.raises(ValueError, match="unknown demosaicing 'cubic'"):
        dofp.raw_to_stokes(np.zeros((4, 4), np.uint8), method="cubic")
    with pytest.raises(ValueError, match="finite and >= 0"):
        dofp.raw_to_stokes(-np.ones((4, 4)))
    with pytest.raises(ValueError, match="uint8"):
        dofp.raw_to_stokes(np.zeros((4, 4), np.uint16), method="vng")
    odd = tmp_path / "odd.png"
    write_raw_png(odd, np.zeros((6, 7), np.uint16), bits=12)
    with pytest.raises(ValueError, match=r"odd\.png: a IMX250MZR mosaic .* got 7x6"):
        dofp.raw_image_to_stokes(odd, "IMX250MZR")
    rgb = tmp_path / "rgb.png"
    import imageio.v3 as iio

    iio.imwrite(rgb, np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(ValueError, match=r"rgb\.png: a raw mosaic must be one grey channel"):
        read_raw(rgb)


def test_missing_polanalyser_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "polanalyser", None)
    with pytest.raises(ImportError, match=r"nesp_s2l2\[dofp\]"):
        dofp.raw_to_stokes(np.zeros((4, 4), np.uint8))
