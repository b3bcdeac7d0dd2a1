"""Config validation: every error names the key and the file."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from data_gen.cli import PRESET_DIR, list_presets
from data_gen.config import ConfigError, load_dataset_config, parse_config


def _write(tmp_path, data, name="scene.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


@pytest.mark.slow
def test_presets_parse():
    presets = list_presets()
    assert {"tiny", "singularity"} <= set(presets)
    for name in presets:
        cfg = load_dataset_config(PRESET_DIR / f"{name}.yaml")
        assert cfg.name == name and cfg.objects and cfg.cameras.groups


@pytest.mark.parametrize(
    ("mutate", "key"),
    [
        (lambda c: c.update(colour=1), "colour"),
        (lambda c: c["render"].update(sp=3), "render.sp"),
        (lambda c: c["materials"].update(foo={"type": "velvet"}), "materials.foo.type"),
        (lambda c: c["materials"]["metal"].update(roughness=0.1), "materials.metal.roughness"),
        (lambda c: c["emitters"].append({"type": "sun"}), "emitters[1].type"),
        (lambda c: c["emitters"][0].update(radiance="bright"), "emitters[0].radiance"),
        (lambda c: c["objects"][0].update(material="wood"), "objects[0].material"),
        (lambda c: c["objects"][0].update(shape="cone"), "objects[0].shape"),
        (lambda c: c["objects"][0].update(size=[1, 1, 1]), "objects[0].size"),
        (lambda c: c["objects"][0].update(radius=-1.0), "objects[0].radius"),
        (lambda c: c["cameras"]["groups"][0].update(split="dev"), "cameras.groups[0].split"),
        (
            lambda c: c["cameras"]["groups"][0].update(placement="spiral"),
            "cameras.groups[0].placement",
        ),
        (lambda c: c["cameras"]["groups"][0].update(count=1.5), "cameras.groups[0].count"),
        (lambda c: c["cameras"]["groups"][0].update(spp=0), "cameras.groups[0].spp"),
        (lambda c: c["render"].update(variant="scalar_rgb"), "render.variant"),
        (lambda c: c["render"].update(max_depth=0), "render.max_depth"),
        (lambda c: c.update(scene_bbox=[[0, 0, 0], [-1, 1, 1]]), "scene_bbox"),
        (lambda c: c.pop("objects"), "objects"),
    ],
)
def test_errors_name_key_and_file(tmp_path, mutate, key, make_config):
    data = make_config()
    mutate(data)
    path = _write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_dataset_config(path)
    message = str(info.value)
    assert str(path) in message and key in message, message


def test_malformed_yaml_and_missing_file(tmp_path):
    path = _write(tmp_path, "name: x\nobjects: [unclosed\n")
    with pytest.raises(ConfigError, match="malformed YAML") as info:
        load_dataset_config(path)
    assert str(path) in str(info.value)
    with pytest.raises(ConfigError, match="not found"):
        load_dataset_config(tmp_path / "absent.yaml")


def test_mesh_file_is_checked(tmp_path, make_config):
    data = make_config(objects=[{"shape": "mesh", "filename": "bunny.obj"}])
    with pytest.raises(ConfigError, match="not found"):
        parse_config(data, "x.yaml", tmp_path)


def test_defaults_and_types(make_config):
    cfg = parse_config(make_config(), "x.yaml")
    assert cfg.render.width == 8 and cfg.render.height == 6
    assert cfg.objects[0].name == "sphere_0"
    assert cfg.materials["metal"].params == {"material": "Al"}
    assert cfg.to_dict()["cameras"]["groups"][0]["count"] == 2


def test_dotlist_overrides_reach_every_section():
    tiny = PRESET_DIR / "tiny.yaml"
    base = load_dataset_config(tiny)
    cfg = load_dataset_config(
        tiny,
        [
            "render.spp=64",
            "render.fov_deg=4.5e1",
            "cameras.groups[1].count=5",
            "materials.gold.material=Ag",
            "emitters[0].radiance=[1, 2, 3]",
            "objects[0].radius=0.25",
            "world_pose.euler_xyz_deg=[0, 0, 90]",
        ],
    )
    assert (cfg.render.spp, cfg.render.fov_deg, cfg.cameras.groups[1].count) == (64, 45.0, 5)
    assert cfg.materials["gold"].params == {"material": "Ag"}
    assert cfg.emitters[0].params == {"radiance": [1.0, 2.0, 3.0]}
    assert cfg.objects[0].radius == 0.25 and cfg.world_pose.euler_xyz_deg == [0.0, 0.0, 90.0]
    assert (base.render.spp, base.cameras.groups[1].count) == (16, 2)  # from the file


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("render.spp=abc", "render.spp: expected int, got 'abc'"),
        ("cameras.groups[2].count=1.5", "cameras.groups[2].count: expected int, got 1.5"),
        ("render.sppp=3", "unknown key 'render.sppp' (known keys under render: fov_deg"),
        ("materials.gold.roughness=0.1", "unknown key 'materials.gold.roughness' (known keys"),
        ("render.spp=0", "render.spp: must be > 0, got 0"),
        ("render.spp", "override 'render.spp' is not of the form key.sub=value"),
    ],
)
def test_override_errors_name_the_key(override, message):
    tiny = PRESET_DIR / "tiny.yaml"
    with pytest.raises(ConfigError) as info:
        load_dataset_config(tiny, [override])
    text = str(info.value)
    assert text.startswith(f"{tiny} + command-line overrides: ") and message in text, text
    assert "\n" not in text


def test_type_error_inside_a_list_of_sections_names_the_index(tmp_path, make_config):
    data = make_config()
    data["cameras"]["groups"].append({"split": "test", "count": "three"})
    path = _write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_dataset_config(path)
    assert str(info.value) == f"{path}: cameras.groups[1].count: expected int, got 'three'"


def _cli(argv, capsys):
    from data_gen.cli import main

    rc = main(argv)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.mark.slow
def test_cli_flags_are_aliases_of_the_dotlist(capsys):
    rc, by_flags, err = _cli(
        ["--config", "tiny", "--show-config", "--spp", "64", "--res", "12", "--seed", "3"],
        capsys,
    )
    assert rc == 0 and err == ""
    dotlist = ["render.spp=64", "render.width=12", "render.height=12", "render.seed=3"]
    rc, by_keys, _ = _cli(["--config", "tiny", "--show-config", *dotlist], capsys)
    assert rc == 0 and by_keys == by_flags
    rc, posed, _ = _cli(["--config", "tiny", "--show-config", "--world-pose", "0,0,90"], capsys)
    assert yaml.safe_load(posed)["world_pose"] == {"euler_xyz_deg": [0.0, 0.0, 90.0]}


@pytest.mark.slow
def test_cli_show_config_round_trips(tmp_path, capsys):
    argv = ["--config", "tiny", "--show-config", "--views", "3", "materials.gold.material=Ag"]
    rc, out, err = _cli(argv, capsys)
    assert rc == 0 and err == ""
    shown = tmp_path / "shown.yaml"
    shown.write_text(out)
    again = load_dataset_config(shown)
    assert sum(g.count for g in again.cameras.groups if g.split == "train") == 3
    assert again.materials["gold"].params == {"material": "Ag"}
    want = load_dataset_config(PRESET_DIR / "tiny.yaml", ["materials.gold.material=Ag"])
    assert [g.count for g in want.cameras.groups] == [4, 2, 1, 2]
    for group, count in zip(want.cameras.groups[:2], (2, 1), strict=True):  # 3 of 4 + 2
        group.count = count
    again.source = want.source
    assert again == want


def test_cli_malformed_yaml_is_one_line_with_file_and_line(tmp_path, capsys):
    path = _write(tmp_path, "name: x\nrender:\n  spp: 4\n   width: 8\n")
    rc, out, err = _cli(["--config", str(path), "--out", str(tmp_path / "d")], capsys)
    assert rc == 2 and out == ""
    assert err.startswith(f"nesp-datagen: error: {path}:4: malformed YAML:"), err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_group_spp_is_per_camera_and_part_of_the_fingerprints(make_config):
    """A group's own spp reaches its placed cameras (the others keep None: render.spp), and
    changes both manifest fingerprints (the renders differ); the variant changes neither."""
    from data_gen.cameras import place_cameras
    from data_gen.manifest import renders_fingerprint, settings_fingerprint

    data = make_config()
    data["cameras"]["groups"].append({"split": "test", "placement": "orbit", "count": 1})
    plain = parse_config(copy.deepcopy(data), "x.yaml")
    data["cameras"]["groups"][0]["spp"] = 512
    cfg = parse_config(copy.deepcopy(data), "x.yaml")
    cams = place_cameras(cfg.cameras, np.eye(3), seed=0)
    first = cfg.cameras.groups[0].count
    assert [c.spp for c in cams[:first]] == [512] * first
    assert len(cams) > first and all(c.spp is None for c in cams[first:])
    assert settings_fingerprint(plain) != settings_fingerprint(cfg)
    assert renders_fingerprint(plain) != renders_fingerprint(cfg)
    data["render"]["variant"] = "scalar_spectral_polarized"
    other_variant = parse_config(data, "y.yaml")
    assert settings_fingerprint(other_variant) == settings_fingerprint(cfg)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (
            lambda c: c["objects"][0].update(radius=-1.0),
            "objects[0].radius: must be > 0.0, got -1.0",
        ),
        (
            lambda c: c["objects"][0].update(shape="cone"),
            "objects[0].shape: unknown shape 'cone' (known: 'sphere', 'box'",
        ),
        (
            lambda c: c["objects"][0].update(euler_xyz_deg=[0, 0, 1]),
            "unknown key 'objects[0].euler_xyz_deg' (known keys under objects[0]: background,",
        ),
        (
            lambda c: c["materials"].update(foo={"type": "velvet"}),
            "materials.foo.type: unknown type 'velvet' (known: 'diffuse', 'plastic'",
        ),
        (
            lambda c: c["emitters"][0].update(radiance={"wavelengths_nm": [500], "values": [1]}),
            "emitters[0].radiance.values: need one value per wavelength (1, at least 2)",
        ),
        (lambda c: c["render"].update(fov_deg=float("nan")), "render.fov_deg: expected a finite"),
    ],
)
def test_spec_errors_are_one_line_with_the_full_key_path(tmp_path, mutate, message, make_config):
    """The discriminated unions (shape, type) report the spec's own key path, not pydantic's
    tag-qualified location, and only the keys of that shape or type are accepted."""
    data = make_config()
    mutate(data)
    path = _write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_dataset_config(path)
    assert str(info.value).startswith(f"{path}: {message}"), str(info.value)
    assert "\n" not in str(info.value)


def test_sampler_is_part_of_the_fingerprints_and_needs_square_counts(make_config):
    from data_gen.manifest import settings_fingerprint
    from data_gen.scene import SENSOR_ID, scene_dict
    from data_gen.variant import set_variant

    set_variant("scalar_spectral_polarized")

    data = make_config()
    data["render"]["spp"] = 16
    plain = parse_config(copy.deepcopy(data), "x.yaml")
    data["render"]["sampler"] = "independent"  # the default, spelt out: the same dataset
    assert settings_fingerprint(parse_config(copy.deepcopy(data), "x.yaml")) == (
        settings_fingerprint(plain)
    )
    data["render"]["sampler"] = "multijitter"
    jittered = parse_config(copy.deepcopy(data), "x.yaml")
    assert settings_fingerprint(jittered) != settings_fingerprint(plain)
    sensor = scene_dict(jittered, 8, 8, 16, np.eye(3), np.eye(4))[SENSOR_ID]
    assert sensor["sampler"] == {"type": "multijitter", "sample_count": 16}
    data["cameras"]["groups"][0]["spp"] = 128
    with pytest.raises(
        ConfigError,
        match=r"cameras.groups\[0\].spp: the multijitter sampler "
        r"needs a square sample count \(121 or 144\), got 128",
    ):
        parse_config(copy.deepcopy(data), "x.yaml")
    data["cameras"]["groups"][0]["spp"] = 144
    data["render"]["spp"] = 8
    with pytest.raises(ConfigError, match=r"render.spp: .* \(4 or 9\), got 8"):
        parse_config(copy.deepcopy(data), "x.yaml")
    data["render"]["sampler"] = "stratified"
    with pytest.raises(ConfigError, match="render.sampler"):
        parse_config(copy.deepcopy(data), "x.yaml")
