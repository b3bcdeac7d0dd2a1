"""The simulated polarization camera (data_gen.capture) and its angle convention vs Mitsuba.

Sensor physics: shot noise is Poisson on electrons (variance = mean), read noise adds its
variance, the gain maps the full well to 2^bits − 1, saturation clips and is reported.
Convention pin: a camera (narrow field of view) rolled by ρ looks at the sky through a
polarizer whose axis is the world horizontal (the dome of the seam scenes, AoLP 0 for a
level camera): the Mitsuba camera frame then sees AoLP = −ρ, and the DoFP path (simulated
sensor → 16-bit PNG → raw_to_stokes) must give the same s2 sign and angle as Mitsuba's own
Stokes output.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from data_gen.capture import CaptureConfig, simulate_dofp, white_level
from data_gen.config import ConfigError, parse_config
from data_gen.dataset import generate
from nesp_s2l2.data import load_dataset
from nesp_s2l2.stokes import aolp


def _uniform(h: int, w: int, s) -> np.ndarray:
    return np.broadcast_to(np.asarray(s, float), (h, w, 3, 4)).copy()


def test_shot_and_read_noise_statistics():
    """Unpolarized I_θ = 0.25 at exposure 0.8: mean = 0.2 full well; variance in electrons =
    mean (Poisson) + read_noise²; DN = electrons · 4095 / full_well."""
    cfg = CaptureConfig(kind="dofp", exposure=0.8, full_well=10000.0, read_noise=20.0)
    dn, saturated = simulate_dofp(_uniform(200, 200, [0.5, 0, 0, 0]), cfg, np.random.default_rng(1))
    assert dn.dtype == np.uint16 and not saturated.any()
    electrons = dn.astype(float) * 10000.0 / 4095
    mean = 0.8 * 10000.0 * 0.25
    assert abs(electrons.mean() - mean) < 0.01 * mean**0.5 * 10
    var = electrons.var()
    quant = (10000.0 / 4095) ** 2 / 12
    np.testing.assert_allclose(var, mean + 20.0**2 + quant, rtol=0.03)
    quiet = CaptureConfig(kind="dofp", exposure=0.8, full_well=10000.0, read_noise=0.0)
    dn0, _ = simulate_dofp(_uniform(200, 200, [0.5, 0, 0, 0]), quiet, np.random.default_rng(1))
    np.testing.assert_allclose((dn0 * 10000.0 / 4095).var(), mean + quant, rtol=0.03)


def test_polarizer_cells_see_malus_law():
    """Fully polarized light at 0° (s1 = s0): the 0° pixels get all of it, 90° none, 45° and
    135° half (the cell layout [[90, 45], [135, 0]])."""
    cfg = CaptureConfig(kind="dofp", exposure=1.0, full_well=1e9, read_noise=0.0, bits=16)
    dn, _ = simulate_dofp(_uniform(4, 4, [0.8, 0.8, 0, 0]), cfg, np.random.default_rng(0))
    top = 2**16 - 1
    np.testing.assert_allclose(dn[1::2, 1::2] / top, 0.8, atol=1e-4)  # 0°
    np.testing.assert_allclose(dn[0::2, 0::2] / top, 0.0, atol=1e-4)  # 90°
    np.testing.assert_allclose(dn[0::2, 1::2] / top, 0.4, atol=1e-4)  # 45°
    np.testing.assert_allclose(dn[1::2, 0::2] / top, 0.4, atol=1e-4)  # 135°
    # +45° light (s2 = s0): the 45° pixel passes it, 135° blocks it
    dn, _ = simulate_dofp(_uniform(4, 4, [0.8, 0, 0.8, 0]), cfg, np.random.default_rng(0))
    np.testing.assert_allclose(dn[0::2, 1::2] / top, 0.8, atol=1e-4)
    np.testing.assert_allclose(dn[1::2, 0::2] / top, 0.0, atol=1e-4)


def test_colour_sensor_picks_the_bayer_channel():
    cfg = CaptureConfig(kind="dofp", sensor="IMX250MYR", full_well=1e9, read_noise=0.0, bits=16)
    s = _uniform(8, 8, [0, 0, 0, 0])
    s[..., 0] = [0.2, 0.5, 0.9]  # unpolarized R, G, B
    dn, _ = simulate_dofp(s, cfg, np.random.default_rng(0))
    top = 2**16 - 1
    np.testing.assert_allclose(dn[0:2, 0:2] / top, 0.1, atol=1e-4)  # R cell
    np.testing.assert_allclose(dn[0:2, 2:4] / top, 0.25, atol=1e-4)  # G
    np.testing.assert_allclose(dn[2:4, 0:2] / top, 0.25, atol=1e-4)  # G
    np.testing.assert_allclose(dn[2:4, 2:4] / top, 0.45, atol=1e-4)  # B


def test_saturation_and_quantization():
    """A full well reads the top code (read noise cannot hide it); darker pixels do not."""
    cfg = CaptureConfig(kind="dofp", exposure=4.0, bits=12)  # I = 0.25 -> exactly full
    s = _uniform(4, 6, [0.5, 0, 0, 0])
    s[:2, :, :, 0] = 0.01
    dn, saturated = simulate_dofp(s, cfg, np.random.default_rng(0))
    assert (saturated == (dn == 4095)).all()
    assert 0 < saturated[2:].sum() < 12  # Poisson around a full well: about half of them
    dn, saturated = simulate_dofp(
        s, CaptureConfig(kind="dofp", exposure=8.0), np.random.default_rng(0)
    )
    assert (dn[2:] == 4095).all() and saturated[2:].all()
    assert not saturated[:2].any() and dn.max() <= 4095 and dn.min() >= 0
    assert white_level(cfg) == 4095 * 16


@pytest.mark.parametrize(
    ("capture", "pattern"),
    [
        ({"kind": "film"}, r"capture\.kind: expected one of 'stokes' or 'dofp', got 'film'"),
        (
            {"kind": "dofp", "sensor": "IMX999"},
            r"capture\.sensor: expected one of 'IMX250MZR' or 'IMX250MYR', got 'IMX999'",
        ),
        ({"kind": "dofp", "exposure": 0}, r"capture\.exposure: .*must be > 0"),
        ({"kind": "dofp", "bits": 20}, r"capture\.bits: must be <= 16, got 20"),
        ({"kind": "dofp", "gain": 2}, r"unknown key 'capture\.gain'"),
    ],
)
def test_capture_config_errors(make_config, capture, pattern):
    with pytest.raises(ConfigError, match=rf"cam\.yaml: {pattern}"):
        parse_config(make_config(capture=capture), "cam.yaml")


def test_capture_needs_whole_cells(make_config):
    cfg = make_config(render={"width": 9, "height": 6}, capture={"kind": "dofp"})
    with pytest.raises(ConfigError, match=r"capture\.sensor: .*multiples of 2.*9x6"):
        parse_config(cfg, "odd.yaml")
    cfg = make_config(
        render={"width": 6, "height": 6}, capture={"kind": "dofp", "sensor": "IMX250MYR"}
    )
    with pytest.raises(ConfigError, match="multiples of 4"):
        parse_config(cfg, "myr.yaml")
    assert (
        parse_config(make_config(render={"width": 9, "height": 6}), "x.yaml").capture.kind
        == "stokes"
    )


@pytest.mark.mitsuba
@pytest.mark.slow
@pytest.mark.parametrize("roll_deg", [30.0, -30.0])
def test_dofp_path_keeps_mitsubas_s2_sign(tmp_path, make_config, roll_deg):
    pytest.importorskip("polanalyser", reason="needs the [dofp] extra (OpenCV)")
    cfg = parse_config(
        make_config(
            render={"width": 8, "height": 8, "spp": 32, "max_depth": 3, "fov_deg": 2.0},
            cameras={
                "target": [0, 0, 1],
                "radius": 4.0,
                "groups": [
                    {
                        "split": "train",
                        "placement": "orbit",
                        "azimuths_deg": [35.0],
                        "roll_deg": roll_deg,
                    }
                ],
            },
            materials={"pol": {"type": "polarizer", "theta_deg": 0}},
            objects=[{"shape": "sphere", "radius": 40, "material": "pol", "background": True}],
            scene_bbox=[[-1, -1, 0], [1, 1, 2]],
            capture={"kind": "dofp", "exposure": 0.8, "full_well": 1e6, "bits": 16, "seed": 3},
        ),
        "dome_dofp.yaml",
    )
    generate(cfg, tmp_path / "ds", previews=False, progress=False)
    meta = json.loads((tmp_path / "ds" / "transforms.json").read_text())
    assert meta["capture"]["sensor"] == "IMX250MZR" and meta["capture"]["png_shift"] == 0
    clean = load_dataset(tmp_path / "ds").splits["train"][0]
    raw = load_dataset(tmp_path / "ds", image_key="raw_file_path").splits["train"][0]
    assert raw.stokes.shape == (8, 8, 1, 4) and raw.mask.shape == (8, 8, 1, 4)
    assert not raw.mask[..., 3].any() and raw.mask[..., :3].all()
    mono_clean = clean.stokes.to(torch.float64).mean(2)  # the mono sensor sees mean R, G, B
    mono_raw = raw.stokes.to(torch.float64)[:, :, 0]
    expected = -math.radians(roll_deg)  # Mitsuba camera frame rolled by +roll
    for s in (mono_clean, mono_raw):
        assert bool((torch.sign(s[..., 2]) == math.copysign(1.0, math.sin(2 * expected))).all())
        # the angle of the image-mean Stokes vector (the render's colour noise, mixed across
        # the 2x2 cells by demosaicing, moves single pixels by a few degrees)
        diff = (float(aolp(s.mean((0, 1)))) - expected + math.pi / 2) % math.pi - math.pi / 2
        assert abs(diff) < math.radians(1.0)
    # same scale as the clean render (white level and exposure undone)
    np.testing.assert_allclose(
        mono_raw[..., :3].mean((0, 1)).numpy(), mono_clean[..., :3].mean((0, 1)).numpy(), atol=0.01
    )


@pytest.mark.mitsuba
def test_recapture_from_renders_equals_a_fresh_capture(tmp_path, make_config):
    """``renders_from``: one clean render, captured again at another exposure, gives the same
    raw mosaics (bytes) and frames as generating that capture from scratch, without
    rendering; a source rendered with other settings is refused."""
    render = {
        "width": 8,
        "height": 6,
        "spp": 4,
        "max_depth": 3,
        "variant": "scalar_spectral_polarized",
    }
    dofp = {"kind": "dofp", "exposure": 2.5, "seed": 5}
    clean = parse_config(make_config(render=render), "clean.yaml")
    generate(clean, tmp_path / "clean", previews=False, progress=False)
    fresh = parse_config(make_config(render=render, capture=dofp), "dofp.yaml")
    generate(fresh, tmp_path / "fresh", previews=False, progress=False)
    generate(
        fresh, tmp_path / "again", previews=False, progress=False, renders_from=tmp_path / "clean"
    )
    raws = sorted(
        p.relative_to(tmp_path / "fresh") for p in (tmp_path / "fresh").rglob("*_raw.png")
    )
    assert len(raws) == 2
    for rel in raws:
        assert (tmp_path / "again" / rel).read_bytes() == (tmp_path / "fresh" / rel).read_bytes()
    frames = [
        json.loads((tmp_path / d / "transforms.json").read_text())["frames"]
        for d in ("fresh", "again")
    ]
    assert frames[0] == frames[1]
    brighter = parse_config(make_config(render=render, capture={**dofp, "exposure": 5.0}), "b.yaml")
    generate(
        brighter, tmp_path / "b", previews=False, progress=False, renders_from=tmp_path / "clean"
    )
    assert (tmp_path / "b" / raws[0]).read_bytes() != (tmp_path / "fresh" / raws[0]).read_bytes()
    other = parse_config(make_config(render={**render, "spp": 8}, capture=dofp), "spp8.yaml")
    with pytest.raises(ValueError, match="renders-from: .*clean was made from other settings"):
        generate(
            other, tmp_path / "x", previews=False, progress=False, renders_from=tmp_path / "clean"
        )
