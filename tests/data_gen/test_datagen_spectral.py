"""Narrow-band rendering (render.spectral) against spectra known analytically.

1. A polarizer dome under an emitter of known spectrum L(λ): the sky is (L/2)(1, 1, 0, 0) in
   the camera frame, so each band image must be half the BOX AVERAGE of L over the band. L has
   a kink inside a band, where the box average (0.7) differs from L at the band centre (1.0):
   point sampling at the centre, a wrong bandwidth or a band shifted by one all fail.
2. A conductor mirror with dispersive (n(λ), k(λ)) under unpolarized light of spectrum L(λ):
   the camera looks along +x at a mirror whose plane of incidence is vertical, so the reflected
   light is s-polarized along the camera's x axis: per band (s0, s1) = box average of
   L (Rs + Rp)/2 and L (Rs − Rp)/2 from the Fresnel equations of n + ik (s2 = s3 = 0). The
   degree of polarization changes from band to band.
3. The RGB preview: CIE 1931 of a flat spectrum is equal-energy white (X = Y = Z), per Stokes
   component.

Both Mitsuba code paths of the integrator (scalar: Python indexing; LLVM: vectorized selects)
are run; the LLVM one is skipped without a working libLLVM >= 17.
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
import torch

from data_gen.config import ConfigError, parse_config
from data_gen.dataset import generate
from data_gen.variant import SCALAR_VARIANT, choose_variant
from nesp_s2l2.data import load_dataset
from nesp_s2l2.io.exr import read_exr_channels, read_stokes_exr, write_exr_channels
from tests.core.core_helpers import euler_xyz_deg

pytestmark = pytest.mark.mitsuba


@pytest.fixture(params=["scalar", "llvm"])
def variant(request):
    if request.param == "scalar":
        return SCALAR_VARIANT
    name, _ = choose_variant("auto")
    if name == SCALAR_VARIANT:
        pytest.skip("no working libLLVM >= 17 on this machine")
    return name


def _box_average(f, centre: float, width: float, n: int = 20001) -> np.ndarray:
    lam = np.linspace(centre - width / 2, centre + width / 2, n)
    return np.trapezoid(f(lam), lam, axis=-1) / width


@pytest.mark.slow
def test_dome_sky_bands_are_box_averages_of_the_emitter(tmp_path, make_config, variant):
    knots, values = [440.0, 457.0, 459.0, 490.0, 530.0], [0.0, 0.0, 1.0, 1.0, 3.0]
    bands, width = [450.0, 460.0, 470.0, 520.0], 10.0
    cfg = parse_config(
        make_config(
            render={
                "width": 8,
                "height": 8,
                "spp": 64,
                "max_depth": 3,
                "variant": variant,
                "spectral": {"bands_nm": bands, "bandwidth_nm": width},
            },
            cameras={
                "target": [0, 0, 1],
                "radius": 4.0,
                "groups": [{"split": "test", "placement": "orbit", "azimuths_deg": [35.0]}],
            },
            materials={"pol": {"type": "polarizer", "theta_deg": 0}},
            emitters=[
                {"type": "constant", "radiance": {"wavelengths_nm": knots, "values": values}}
            ],
            objects=[{"shape": "sphere", "radius": 40, "material": "pol", "background": True}],
            scene_bbox=[[-1, -1, 0], [1, 1, 2]],
        ),
        "dome.yaml",
    )
    generate(cfg, tmp_path / "dome", previews=False, progress=False)
    ds = load_dataset(tmp_path / "dome")
    assert ds.wavelengths_nm == bands and ds.channels == ["450", "460", "470", "520"]
    sky = ds.splits["test"][0].stokes.double().numpy().mean(axis=(0, 1))  # (K, 4)
    expected = np.array(
        [0.5 * _box_average(lambda x: np.interp(x, knots, values), c, width) for c in bands]
    )
    np.testing.assert_allclose(expected, [0.0, 0.35, 0.5, 1.25], atol=1e-4)  # the oracle
    np.testing.assert_allclose(sky[:, 0], expected, atol=0.02 * expected.max())
    np.testing.assert_allclose(sky[:, 1], expected, atol=0.02 * expected.max())  # horizontal
    np.testing.assert_allclose(sky[:, 2:], 0.0, atol=1e-3)
    # the kinked band: its box average, far from the value at its centre (0.5)
    assert abs(sky[1, 0] - 0.35) < 0.03


def _fresnel(n: np.ndarray, k: np.ndarray, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """(Rs, Rp) of a conductor of complex IOR n + ik at incidence ``theta`` (from air)."""
    eta = n + 1j * k
    c = math.cos(theta)
    t = np.sqrt(eta**2 - math.sin(theta) ** 2)
    rs = (c - t) / (c + t)
    rp = (eta**2 * c - t) / (eta**2 * c + t)
    return np.abs(rs) ** 2, np.abs(rp) ** 2


@pytest.mark.slow
def test_conductor_mirror_bands_follow_the_fresnel_equations(tmp_path, make_config, variant):
    nm = [400.0, 500.0, 600.0, 700.0]
    n_values, k_values = [1.6, 1.0, 0.25, 0.15], [1.9, 1.9, 3.0, 4.0]  # gold-like dispersion
    light_nm, light = [400.0, 700.0], [2.0, 0.5]
    bands, width = [460.0, 540.0, 620.0], 20.0
    theta = math.radians(65.0)
    normal = np.array([-math.cos(theta), 0.0, math.sin(theta)])  # plane of incidence x-z
    x = np.array([0.0, 1.0, 0.0])
    rot = np.stack((x, np.cross(normal, x), normal), axis=-1)  # takes +z to the normal
    cfg = parse_config(
        make_config(
            render={
                "width": 3,
                "height": 3,
                "spp": 256,
                "max_depth": 3,
                "fov_deg": 1.0,
                "variant": variant,
                "spectral": {"bands_nm": bands, "bandwidth_nm": width},
            },
            cameras={  # at the origin, looking along +x
                "target": [3.0, 0.0, 0.0],
                "radius": 3.0,
                "groups": [{"split": "test", "placement": "orbit", "azimuths_deg": [180.0]}],
            },
            materials={
                "mirror": {
                    "type": "conductor",
                    "eta": {"wavelengths_nm": nm, "values": n_values},
                    "k": {"wavelengths_nm": nm, "values": k_values},
                }
            },
            emitters=[
                {"type": "constant", "radiance": {"wavelengths_nm": light_nm, "values": light}}
            ],
            objects=[
                {
                    "shape": "rectangle",
                    "center": [3.0, 0.0, 0.0],
                    "size": [4, 4],
                    "euler_xyz_deg": euler_xyz_deg(rot),
                    "material": "mirror",
                }
            ],
        ),
        "mirror.yaml",
    )
    generate(cfg, tmp_path / "mirror", previews=False, progress=False)
    got = load_dataset(tmp_path / "mirror").splits["test"][0].stokes.double().numpy()
    got = got.mean(axis=(0, 1))  # (K, 4); the 1-degree view is all mirror

    def stokes(lam: np.ndarray) -> np.ndarray:
        rs, rp = _fresnel(np.interp(lam, nm, n_values), np.interp(lam, nm, k_values), theta)
        radiance = np.interp(lam, light_nm, light)
        return np.stack((radiance * (rs + rp) / 2, radiance * (rs - rp) / 2))

    expected = np.array([_box_average(stokes, c, width) for c in bands])  # (K, 2)
    np.testing.assert_allclose(got[:, :2], expected, rtol=0.01)
    np.testing.assert_allclose(got[:, 2:], 0.0, atol=2e-3 * expected[:, 0].max())
    dop = got[:, 1] / got[:, 0]
    assert float(np.ptp(dop)) > 0.05, dop  # the polarization changes with the wavelength


def test_rgb_preview_of_a_flat_spectrum_is_equal_energy_white():
    import mitsuba as mi

    from data_gen.spectral import rgb_stokes_preview
    from data_gen.variant import set_variant

    set_variant(SCALAR_VARIANT)
    bands = np.arange(360.0, 831.0, 5.0)
    stokes = np.broadcast_to(np.array([1.0, 0.5, -0.25, 0.0]), (2, 2, len(bands), 4))
    rgb = rgb_stokes_preview(stokes, bands)  # (2, 2, 3, 4)
    xyz = np.stack(
        [np.array(mi.srgb_to_xyz(mi.Color3f(*map(float, rgb[0, 0, :, k])))) for k in range(4)]
    )  # (4, 3)
    np.testing.assert_allclose(xyz, np.outer([1.0, 0.5, -0.25, 0.0], [1, 1, 1]), atol=0.01)


@pytest.mark.parametrize(
    ("spectral", "message"),
    [
        ({"bands_nm": [450, 0.55, 650]}, "mixes units"),
        ({"bands_nm": [4.5e-7]}, "looks like metres"),
        ({"bands_nm": [450, 450]}, "distinct"),
        ({"bands_nm": [450], "bandwidth_nm": 0}, "bandwidth_nm"),
        ({"bands_nm": [365], "bandwidth_nm": 20}, "spectral range"),
        ({"bands_nm": []}, r"bands_nm: expected at least 1 items, got \[\]"),
    ],
)
def test_spectral_config_errors_name_the_key(make_config, spectral, message):
    data = make_config()
    data["render"]["spectral"] = spectral
    with pytest.raises(ConfigError, match=message) as info:
        parse_config(data, "bands.yaml")
    assert "bands.yaml" in str(info.value) and "render.spectral" in str(info.value)


@pytest.mark.parametrize(
    ("radiance", "message"),
    [
        ({"wavelengths_nm": [500, 0.6], "values": [1, 1]}, "mixes units"),
        ({"wavelengths_nm": [500, 600], "values": [1]}, "one value per wavelength"),
        ({"wavelengths_nm": [600, 500], "values": [1, 1]}, "must increase"),
        ({"wavelengths_nm": [300, 500], "values": [1, 1]}, "spectral range"),
        ({"wavelengths_nm": [500, 600], "values": [1, -1]}, ">= 0"),
        (
            {"nm": [500, 600], "values": [1, 1]},
            r"unknown key 'emitters\[0\]\.radiance\.nm' "
            r"\(known keys under emitters\[0\]\.radiance: values, wavelengths_nm",
        ),
    ],
)
def test_spectrum_table_errors_name_the_key(make_config, radiance, message):
    data = make_config(emitters=[{"type": "constant", "radiance": radiance}])
    with pytest.raises(ConfigError, match=message) as info:
        parse_config(data, "sky.yaml")
    assert "sky.yaml" in str(info.value) and "emitters[0].radiance" in str(info.value)


def test_spectral_refuses_a_dofp_capture(make_config):
    data = make_config(capture={"kind": "dofp"})
    data["render"].update(width=8, height=8, spectral={"bands_nm": [500, 600]})
    with pytest.raises(ConfigError, match="capture.kind"):
        parse_config(data, "x.yaml")


@pytest.mark.slow
def test_spectral_tiny_layout_and_loader(spectral_tiny):
    out = spectral_tiny
    doc = json.loads((out / "transforms.json").read_text())
    assert doc["channels"] == ["500", "550", "600"]
    assert doc["spectral"]["bands_nm"] == [500.0, 550.0, 600.0]
    assert doc["spectral"]["bandwidth_nm"] == 10.0
    views = [f["file_path"] for f in doc["frames"]]
    for band in doc["channels"]:
        assert all((out / band / v).is_file() for v in views)
        assert set(read_exr_channels(out / band / views[0])) == {"S0", "S1", "S2", "S3"}
    assert (out / "previews" / "train_000.png").is_file()
    ds = load_dataset(out)
    assert ds.wavelengths_nm == [500.0, 550.0, 600.0]
    stokes = ds.splits["test"][0].stokes
    assert tuple(stokes.shape) == (16, 16, 3, 4)
    dop = stokes[..., 1:].norm(dim=-1) / stokes[..., 0].clamp_min(1e-6)
    assert float(dop.max()) < 1.01  # physically valid in every band
    # the sky (dome under a falling spectrum): 0.95, 0.80, 0.65 = half the emitter's value
    sky = stokes[0, :, :, 0].mean(0).double().numpy()
    np.testing.assert_allclose(sky, [0.95, 0.80, 0.65], atol=0.01)


@pytest.mark.slow
def test_spectral_tiny_rewritten_in_nespof_layout_loads_the_same(spectral_tiny, tmp_path):
    """NeSpoF's own files: transforms_<split>.json, file_path './<split>/r_<i>' without
    extension, lower-case s0..s3 EXRs in <band>/<split>/: the same views, bands, targets."""
    ours = load_dataset(spectral_tiny)
    doc = json.loads((spectral_tiny / "transforms.json").read_text())
    root = tmp_path / "nespof"
    for split in ("train", "val", "test"):
        frames = []
        for i, frame in enumerate(f for f in doc["frames"] if f["split"] == split):
            for band in doc["channels"]:
                image = read_stokes_exr(spectral_tiny / band / frame["file_path"], [""])
                (root / band / split).mkdir(parents=True, exist_ok=True)
                write_exr_channels(
                    root / band / split / f"r_{i}.exr",
                    {f"s{k}": image[:, :, 0, k] for k in range(4)},
                )
            frames.append(
                {"file_path": f"./{split}/r_{i}", "transform_matrix": frame["transform_matrix"]}
            )
        meta = {"camera_angle_x": doc["camera_angle_x"], "scene_bbox": doc["scene_bbox"]}
        (root / f"transforms_{split}.json").write_text(json.dumps({**meta, "frames": frames}))
    theirs = load_dataset(root)
    assert theirs.channels == ours.channels and theirs.wavelengths_nm == ours.wavelengths_nm
    for split in ("train", "val", "test"):
        for a, b in zip(ours.splits[split], theirs.splits[split], strict=True):
            torch.testing.assert_close(a.stokes, b.stokes, rtol=0, atol=0)
            torch.testing.assert_close(a.c2w, b.c2w)


@pytest.mark.slow
def test_spectral_resume_and_overwrite(spectral_tiny, tmp_path, capsys):
    from data_gen.cli import main

    out = tmp_path / "st"
    shutil.copytree(spectral_tiny, out)
    views = [f["file_path"] for f in json.loads((out / "transforms.json").read_text())["frames"]]
    # resume re-renders only the view whose band file is missing
    (out / "550" / views[0]).unlink()
    capsys.readouterr()
    assert main(["--config", "spectral_tiny", "--out", str(out), "--resume", "--quiet"]) == 0
    assert "1/9 views rendered" in capsys.readouterr().out
    assert (out / "550" / views[0]).is_file()
    # overwrite removes band folders the new config does not have
    (out / "700" / "train").mkdir(parents=True)
    assert main(["--config", "spectral_tiny", "--out", str(out), "--overwrite", "--quiet"]) == 0
    assert not (out / "700").exists() and (out / "500" / views[0]).is_file()
