"""Experiment configs: YAML → dataclasses, unknown keys and bad values name key and file."""

from __future__ import annotations

from pathlib import Path

import pytest

from nesp_s2l2.train.config import ExperimentConfig, load_config, save_config

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("path", sorted((REPO / "configs" / "experiments").glob("*.yaml")))
def test_shipped_experiment_configs_load(path):
    config = load_config(path)
    assert isinstance(config, ExperimentConfig)


def test_unknown_key_names_key_and_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("model:\n  head: s2l2\n  widht: 32\n")
    with pytest.raises(ValueError, match=r"bad\.yaml.*unknown key 'model\.widht'"):
        load_config(p)


def test_bad_type_and_bad_value(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("train:\n  steps: many\n")
    with pytest.raises(ValueError, match=r"train\.steps: expected int, got 'many'"):
        load_config(p)
    p.write_text("model:\n  head: nespof\n")
    with pytest.raises(ValueError, match=r"model\.head: expected one of 's2l2', .*got 'nespof'"):
        load_config(p)


def test_overrides_and_round_trip(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("name: x\nmodel:\n  width: 32\n")
    c = load_config(p, ["model.head=duff", "train.loss_weights=[1, 2, 2, 1]", "model.skip=null"])
    assert (c.model.head, c.model.width, c.model.skip) == ("duff", 32, None)
    assert c.train.loss_weights == [1.0, 2.0, 2.0, 1.0]
    with pytest.raises(ValueError, match=r"command-line.*unknown key 'train\.stpes'"):
        load_config(p, ["train.stpes=3"])
    with pytest.raises(ValueError, match="not of the form"):
        load_config(p, ["train.steps"])
    save_config(c, tmp_path / "resolved.yaml")
    assert load_config(tmp_path / "resolved.yaml") == c


def test_dotlist_values_are_yaml_with_exponent_floats(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("train:\n  lr_final: 1e-4\n")  # YAML 1.1 (PyYAML) reads this as a string
    c = load_config(p, ["train.lr=1e-2", "train.max_seconds=2.5e1", "model.width=32"])
    assert type(c.train.lr) is float and c.train.lr == 0.01
    assert c.train.lr_final == 1e-4 and c.train.max_seconds == 25.0
    assert type(c.model.width) is int and c.model.width == 32
    assert load_config(p).train.lr == ExperimentConfig().train.lr  # the file is untouched


def test_type_errors_are_one_line_naming_key_and_source(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text("train:\n  lr: abc\n")
    with pytest.raises(ValueError) as info:
        load_config(p)
    assert str(info.value) == f"{p}: train.lr: expected float, got 'abc'"
    p.write_text("name: x\n")
    with pytest.raises(ValueError) as info:
        load_config(p, ["train.loss_weights=[1, 2, x, 1]"])
    assert str(info.value) == (
        f"{p} + command-line overrides: train.loss_weights[2]: expected float, got 'x'"
    )
    with pytest.raises(ValueError) as info:
        load_config(p, ["model.depth=null"])
    assert "model.depth: expected int, got None" in str(info.value)


def test_unknown_key_lists_the_known_keys(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text("sampler:\n  num_sample: 8\n")
    with pytest.raises(ValueError) as info:
        load_config(p)
    message = str(info.value)
    assert message.startswith(f"{p}: unknown key 'sampler.num_sample'") and "\n" not in message
    assert "known keys under sampler:" in message and "num_samples" in message


def test_null_section_keeps_defaults(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text("name: n\nmodel:\ntrain:\n  steps: 7\n")
    c = load_config(p)
    assert c.model == ExperimentConfig().model and c.train.steps == 7


def _cli(argv, capsys):
    from nesp_s2l2.cli.train import main

    rc = main(argv)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def test_cli_malformed_yaml_is_one_line_with_file_and_line(tmp_path, capsys):
    p = tmp_path / "broken.yaml"
    p.write_text("name: x\ntrain:\n  steps: 3\n  lr: [1e-3\n")
    rc, out, err = _cli(["--config", str(p), "--out", str(tmp_path / "run")], capsys)
    assert rc == 2 and out == ""
    assert err.startswith(f"nesp-train: error: {p}:5: malformed YAML:"), err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_cli_show_config_round_trips(tmp_path, capsys):
    src = REPO / "configs" / "experiments" / "tiny.yaml"
    overrides = ["train.lr=1e-2", "model.head=duff", "model.skip=null"]
    rc, out, err = _cli(["--config", str(src), "--show-config", *overrides], capsys)
    assert rc == 0 and err == ""
    shown = tmp_path / "shown.yaml"
    shown.write_text(out)
    want = load_config(src, overrides)
    assert want.train.lr == 0.01 and want.model.head == "duff"
    assert load_config(shown) == want
    save_config(want, tmp_path / "config.yaml")  # what a run folder holds: the same text
    assert (tmp_path / "config.yaml").read_text() == out
    rc, _, err = _cli(["--config", str(src), "--show-config", "train.lr=abc"], capsys)
    assert rc == 2 and "command-line overrides: train.lr: expected float, got 'abc'" in err


def test_lr_schedules_start_end_and_warm_up():
    """Both schedules go from train.lr to train.lr_final; the cosine one is at their mean
    halfway; the warm-up ramps linearly from lr/100; an unknown schedule is refused."""
    import math

    from nesp_s2l2.train.config import config_from_dict
    from nesp_s2l2.train.schedule import lr_at

    for schedule in ("exponential", "cosine"):
        c = config_from_dict({"train": {"lr": 1e-2, "lr_final": 1e-4, "lr_schedule": schedule}})
        assert math.isclose(lr_at(c, 0.0, 10), 1e-2)
        assert math.isclose(lr_at(c, 1.0, 10), 1e-4)
        assert math.isclose(lr_at(c, 2.0, 10), 1e-4)
    assert math.isclose(lr_at(c, 0.5, 10), 0.5 * (1e-2 + 1e-4))
    e = config_from_dict({"train": {"lr": 1e-2, "lr_final": 1e-4, "lr_schedule": "exponential"}})
    assert math.isclose(lr_at(e, 0.5, 10), 1e-3)
    w = config_from_dict({"train": {"lr": 1e-2, "lr_final": 1e-2, "lr_warmup_steps": 100}})
    assert math.isclose(lr_at(w, 0.0, 0), 1e-4)
    assert math.isclose(lr_at(w, 0.0, 50), 1e-2 * (0.01 + 0.99 * 0.5))
    assert math.isclose(lr_at(w, 0.0, 100), 1e-2)
    with pytest.raises(ValueError, match="lr_schedule"):
        config_from_dict({"train": {"lr_schedule": "step"}})


def test_schema_defaults_are_the_shipped_demo():
    """ExperimentConfig() is configs/experiments/demo.yaml but for the name and data paths:
    a default changed in one and not the other fails here (every section, every key)."""
    demo = load_config(REPO / "configs" / "experiments" / "demo.yaml")
    default = ExperimentConfig()
    assert (demo.model.depth, demo.model.skip, demo.sampler.num_samples) == (2, None, 64)
    demo.name, demo.data.root, demo.data.generate = default.name, default.data.root, None
    assert demo == default
    for section in ("data", "model", "sampler", "train", "eval"):
        assert getattr(demo, section) == getattr(default, section), section


def test_unknown_older_key_and_range_errors_name_key_and_value(tmp_path):
    p = tmp_path / "x.yaml"
    for text, message in [
        ("train:\n  bare_mlp_seconds: 0\n", "unknown key 'train.bare_mlp_seconds'"),
        ("model:\n  depth: 2\n  skip: 2\n", "model.skip: must be in 1 .. depth-1 = 1, got 2"),
        ("train:\n  lr: -1.0\n", "train.lr: must be > 0.0, got -1.0"),
        ("train:\n  loss_weights: [1, 1]\n", "train.loss_weights: "),
        ("train:\n  device: gpu\n", "train.device: "),
        ("eval:\n  bands_nm: [500]\n", "eval.bands_nm: needs model.spectral: true"),
        ("data:\n  bands_nm: [500, 0.6]\n", "data.bands_nm[1] = 0.6: mixes units"),
        ("train:\n  lr: .inf\n", "train.lr: expected a finite number"),
        ("sampler:\n  near: 2.0\n", "sampler.near: 2.0 needs an unbounded scene"),
        ("model:\n  plane_resolutions: [64, 1]\n", "model.plane_resolutions: needs one or"),
        ("model:\n  encoding: hash\n", "model.encoding: "),
    ]:
        p.write_text(text)
        with pytest.raises(ValueError) as info:
            load_config(p)
        assert str(info.value).startswith(f"{p}: ") and message in str(info.value), info.value
        assert "\n" not in str(info.value)


# ------------------------------------------------------------------ presets (base + changes)


def _write(path, text):
    path.write_text(text)
    return path


def test_a_preset_is_its_base_with_its_own_keys_merged_over(tmp_path):
    _write(tmp_path / "root.yaml", "name: root\nmodel: {width: 48, depth: 3}\ntrain: {lr: 0.01}\n")
    _write(tmp_path / "mid.yaml", "base: root.yaml\nname: mid\nmodel: {depth: 4}\n")
    sub = tmp_path / "sub"
    sub.mkdir()
    leaf = _write(sub / "leaf.yaml", "base: ../mid.yaml\ntrain: {steps: 7}\n")
    cfg = load_config(leaf, ["model.width=40"])
    assert cfg.name == "mid"  # inherited
    assert (cfg.model.width, cfg.model.depth) == (40, 4)  # override > leaf > mid > root
    assert (cfg.train.lr, cfg.train.steps) == (0.01, 7)  # sections merge key by key


@pytest.mark.parametrize(
    ("files", "message"),
    [
        (
            {"a.yaml": "base: b.yaml\n", "b.yaml": "base: a.yaml\n"},
            r"b\.yaml: base: 'a\.yaml' makes a cycle",
        ),
        ({"a.yaml": "base: missing.yaml\n"}, r"a\.yaml: base: 'missing\.yaml' not found"),
        ({"a.yaml": "base: [x]\n"}, r"a\.yaml: base: expected the path of a config file"),
    ],
)
def test_a_bad_base_is_one_line_naming_the_file(tmp_path, files, message):
    for name, text in files.items():
        _write(tmp_path / name, text)
    with pytest.raises(ValueError, match=message) as err:
        load_config(tmp_path / "a.yaml")
    assert "\n" not in str(err.value)


def test_every_shipped_preset_names_a_base_and_only_what_it_changes():
    """Presets cannot drift: each experiment config but the default builds on another, and
    sets no key to the value it inherits (a restated key would not follow its base)."""
    from nesp_s2l2.io.config import read_layered, read_yaml

    root = Path(__file__).resolve().parents[2] / "configs" / "experiments"
    for path in sorted(root.glob("*.yaml")):
        own = read_yaml(path)
        if path.name == "demo.yaml":
            assert "base" not in own
            continue
        assert "base" in own, f"{path.name}: a preset names its base"
        inherited = read_layered(root / own["base"])
        for section, values in own.items():
            if isinstance(values, dict):
                for key, value in values.items():
                    assert inherited.get(section, {}).get(key, object()) != value, (
                        f"{path.name}: {section}.{key} restates its base's value {value!r}"
                    )


def test_every_config_the_docs_name_loads():
    """Each configs/… file that README.md or docs/ names loads with its own loader."""
    import re

    from data_gen.config import load_dataset_config
    from nesp_s2l2.experiments.sweep.spec import load_sweep_spec

    repo = Path(__file__).resolve().parents[2]
    pages = [repo / "README.md", *(repo / "docs").rglob("*.md")]
    named = set()
    for page in pages:
        named |= set(
            re.findall(r"configs/(?:experiments|sweeps|data)/[\w.-]+\.yaml", page.read_text())
        )
    assert len(named) >= 8
    for rel in sorted(named):
        path = repo / rel
        assert path.is_file(), f"the docs name {rel}, which does not exist"
        kind = rel.split("/")[1]
        {"experiments": load_config, "sweeps": load_sweep_spec, "data": load_dataset_config}[kind](
            path
        )
