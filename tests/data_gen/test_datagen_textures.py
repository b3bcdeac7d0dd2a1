"""Textured reflectances: the checkerboard and bitmap textures land where their texture
coordinates say, with the analytic radiance of a diffuse surface under a constant sky; the
generated noise bitmaps are deterministic; texture keys are validated like every other key."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

from data_gen.config import ConfigError, load_dataset_config, parse_config
from data_gen.config_specs import NoiseSpec
from data_gen.manifest import renders_fingerprint, settings_fingerprint
from data_gen.render import ViewRenderer
from data_gen.textures import noise_texture
from nesp_s2l2.data.poses import look_at

SCALAR = "scalar_spectral_polarized"
SKY = 1.5  # constant emitter radiance: a lone diffuse plane reflects albedo · SKY
FOV = 40.0
# Looking straight down at the 2 x 2 rectangle from this height, the square image spans
# exactly x, y in [-1, 1] (a plane parallel to the image maps to it linearly).
HEIGHT = 1.0 / math.tan(math.radians(FOV / 2))
DOWN = look_at([0.0, 0.0, HEIGHT], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])


def _plane_config(make_config, texture, tmp_path=None):
    data = make_config(
        render={"width": 16, "height": 16, "spp": 16, "max_depth": 2, "variant": SCALAR},
        materials={"floor": {"type": "diffuse", "reflectance": texture}},
        emitters=[{"type": "constant", "radiance": SKY}],
        objects=[{"name": "floor", "shape": "rectangle", "size": [2, 2], "material": "floor"}],
        render_fov=None,
    )
    data.pop("render_fov")
    data["render"]["fov_deg"] = FOV
    return parse_config(data, "plane.yaml", tmp_path)


def _render(cfg, spp):
    renderer = ViewRenderer(cfg, 16, 16, spp, SCALAR, np.eye(3), DOWN)
    return renderer.render(DOWN, seed=3)


def _uv_samples(size: int, sub: int) -> tuple[np.ndarray, np.ndarray]:
    """(size, size, sub²) texture coordinates of sub × sub points inside each pixel of the
    downward view (row 0 at the top of the image: +y; column 0 at -x)."""
    t = (np.arange(size * sub) + 0.5) / (size * sub)  # across the image, 0 … 1
    x = 2 * t - 1
    y = 1 - 2 * t
    xx, yy = np.meshgrid(x, y)  # (rows, cols)
    u, v = 0.5 * (xx + 1), 0.5 * (yy + 1)  # a rectangle's uv: (x, y) in [-1, 1] → [0, 1]

    def blocks(a):
        return a.reshape(size, sub, size, sub).transpose(0, 2, 1, 3).reshape(size, size, -1)

    return blocks(u), blocks(v)


@pytest.mark.mitsuba
def test_checkerboard_colours_land_on_their_squares(make_config):
    """Each pixel is SKY × (the fraction of its footprint on color0 · color0 + the rest ·
    color1), with (u, v) scaled by [1.5, 1]: a swapped u and v, a wrong scale, a flipped image
    axis or swapped colours put the squares elsewhere."""
    c0, c1 = 0.8, 0.2
    cfg = _plane_config(
        make_config, {"type": "checkerboard", "color0": c0, "color1": c1, "scale": [1.5, 1]}
    )
    s0 = _render(cfg, spp=512)[..., 0].mean(-1)  # (16, 16) grey: all channels alike
    u, v = _uv_samples(16, 24)
    su, sv = 1.5 * u, 1 * v
    on_c0 = ((su % 1) > 0.5) == ((sv % 1) > 0.5)
    expected = SKY * (c0 * on_c0 + c1 * ~on_c0).mean(-1)
    np.testing.assert_allclose(s0, expected, atol=0.06 * SKY)
    pure0, pure1 = on_c0.all(-1), (~on_c0).all(-1)
    assert pure0.sum() > 40 and pure1.sum() > 40
    np.testing.assert_allclose(s0[pure0].mean() / s0[pure1].mean(), c0 / c1, rtol=0.04)
    np.testing.assert_allclose(s0[pure0].mean(), SKY * c0, rtol=0.03)


@pytest.mark.mitsuba
def test_noise_bitmap_renders_its_reflectance(make_config):
    """The rendered plane is SKY × the bitmap, block-averaged over each pixel's footprint: the
    image mean matches the bitmap's mean reflectance per channel within noise, and the image
    follows the bitmap's detail (row 0 of the bitmap at v = 0, the -y edge)."""
    spec = {"resolution": 64, "seed": 5, "octaves": 4, "cells": 2, "contrast": 0.6}
    cfg = _plane_config(make_config, {"type": "bitmap", "noise": spec})
    image = _render(cfg, spp=256)[..., 0]  # (16, 16, 3) s0
    bitmap = noise_texture(NoiseSpec(**spec))  # (64, 64, 3)
    blocks = bitmap.reshape(16, 4, 16, 4, 3).mean((1, 3))  # per pixel, bitmap row order
    expected = SKY * blocks[::-1]  # image row 0 (top, +y) is the bitmap's last row (v = 1)
    np.testing.assert_allclose(image.mean((0, 1)), SKY * bitmap.mean((0, 1)), rtol=0.03)
    detail = np.corrcoef(image.mean(-1).ravel(), expected.mean(-1).ravel())[0, 1]
    flipped = np.corrcoef(image.mean(-1).ravel(), SKY * blocks.mean(-1).ravel())[0, 1]
    assert detail > 0.9 > flipped + 0.2, (detail, flipped)
    # Spectral rendering samples wavelengths: single colour channels carry colour noise, their
    # mean over R, G, B much less.
    np.testing.assert_allclose(image.mean(-1), expected.mean(-1), atol=0.08 * SKY)


def test_noise_texture_is_deterministic_per_seed():
    """Equal specs give equal pixels (also after the cache is dropped), another seed other
    pixels; the statistics are the spec's; its lattice wraps around (tileable)."""
    from data_gen import textures

    spec = NoiseSpec(resolution=128, seed=3, octaves=5, cells=4, contrast=0.3, saturation=0.0)
    first = np.array(noise_texture(spec))
    textures._noise_cached.cache_clear()
    np.testing.assert_array_equal(noise_texture(spec), first)
    other = noise_texture(spec.model_copy(update={"seed": 4}))
    assert abs(np.corrcoef(first[..., 0].ravel(), other[..., 0].ravel())[0, 1]) < 0.3
    assert first.shape == (128, 128, 3) and first.dtype == np.float32
    np.testing.assert_allclose(first.mean(), spec.mean, rtol=0.02)
    np.testing.assert_allclose(first.std() / first.mean(), spec.contrast, rtol=0.05)
    np.testing.assert_array_equal(first[..., 0], first[..., 2])  # saturation 0: grey
    step = np.abs(np.diff(first[..., 0], axis=0)).mean()
    seam = np.abs(first[0, :, 0] - first[-1, :, 0]).mean()
    assert seam < 2 * step  # the wrap from the last row to the first is an ordinary step
    colour = noise_texture(spec.model_copy(update={"saturation": 1.0}))
    assert abs(np.corrcoef(colour[..., 0].ravel(), colour[..., 1].ravel())[0, 1]) < 0.3


def test_textures_are_part_of_the_fingerprints(tmp_path, make_config):
    """A changed texture file or noise seed changes both manifest fingerprints; configs
    without textures keep theirs (the key is absent)."""
    from data_gen import manifest
    from nesp_s2l2.io.manifest import fingerprint

    (tmp_path / "wood.png").write_bytes(b"one")
    by_file = _plane_config(make_config, {"type": "bitmap", "filename": "wood.png"}, tmp_path)
    prints = (settings_fingerprint(by_file), renders_fingerprint(by_file))
    (tmp_path / "wood.png").write_bytes(b"two")
    assert settings_fingerprint(by_file) != prints[0]
    assert renders_fingerprint(by_file) != prints[1]
    noise = {"type": "bitmap", "noise": {"resolution": 16, "octaves": 2}}
    a = _plane_config(make_config, noise)
    noise["noise"]["seed"] = 1
    assert settings_fingerprint(a) != settings_fingerprint(_plane_config(make_config, noise))
    plain = _plane_config(make_config, 0.5)
    data = plain.to_dict()
    data.pop("source")
    data["render"].pop("variant")
    assert manifest.settings_fingerprint(plain) == fingerprint(data)


def test_texture_config_round_trips(tmp_path, make_config):
    """``to_yaml_dict`` writes textures back in a form that parses to an equal config."""
    (tmp_path / "wood.png").write_bytes(b"png")
    texture = {"type": "bitmap", "filename": "wood.png", "scale": [2, 3], "raw": True}
    cfg = _plane_config(make_config, texture, tmp_path)
    again = parse_config(cfg.to_yaml_dict(), "again.yaml")
    assert again.materials == cfg.materials
    assert again.materials["floor"].reflectance.filename == str(tmp_path / "wood.png")


_CHECKER = {"type": "checkerboard", "color0": 0.8, "color1": 0.2}


@pytest.mark.parametrize(
    ("texture", "message"),
    [
        (
            {**_CHECKER, "color0": -1},
            "materials.floor.reflectance.color0: must be >= 0.0, got -1",
        ),
        ({**_CHECKER, "scale": [1, 0]}, "materials.floor.reflectance.scale[1]: must be > 0"),
        (
            {**_CHECKER, "colour1": 0.3},
            "unknown key 'materials.floor.reflectance.colour1' (known keys under "
            "materials.floor.reflectance: color0, color1, scale, type)",
        ),
        ({"type": "marble"}, "materials.floor.reflectance.type: unknown type 'marble'"),
        ({"type": "bitmap"}, "materials.floor.reflectance.filename: give exactly one of"),
        (
            {"type": "bitmap", "filename": "none.png"},
            "materials.floor.reflectance.filename: file not found",
        ),
        (
            {"type": "bitmap", "noise": {"resolution": 64, "octaves": 6}},
            "materials.floor.reflectance.noise.octaves: the finest layer has 128 cells",
        ),
        (
            {"type": "bitmap", "noise": {"seed": 1.5}},
            "materials.floor.reflectance.noise.seed: expected int",
        ),
        (
            {"type": "bitmap", "noise": {"contrast": 0.2}, "raw": True},
            "materials.floor.reflectance.raw: only for a filename",
        ),
        (
            {"type": "bitmap", "noise": {}, "wrap_mode": "tile"},
            "materials.floor.reflectance.wrap_mode: expected one of",
        ),
    ],
)
def test_texture_errors_name_the_key_path(tmp_path, make_config, texture, message):
    data = make_config(materials={"floor": {"type": "diffuse", "reflectance": texture}})
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as info:
        load_dataset_config(path)
    assert str(info.value).startswith(f"{path}: {message}"), str(info.value)
    assert "\n" not in str(info.value)


def test_textures_only_where_mitsuba_takes_them(tmp_path, make_config):
    """Plastic and pplastic take a textured diffuse_reflectance; a conductor's colours stay
    colours (its key path is named)."""
    for kind in ("plastic", "pplastic"):
        data = make_config(materials={"metal": {"type": kind, "diffuse_reflectance": _CHECKER}})
        parse_config(copy.deepcopy(data), "m.yaml")
    data = make_config(materials={"metal": {"type": "conductor", "specular_reflectance": _CHECKER}})
    with pytest.raises(ConfigError, match=r"materials\.metal\.specular_reflectance"):
        parse_config(data, "m.yaml")
