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
    with pytest.raises(ValueError, match=r"model\.head = 'nespof'"):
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


def test_lr_schedules_start_end_and_warm_up():
    """Both schedules go from train.lr to train.lr_final; the cosine one is at their mean
    halfway; the warm-up ramps linearly from lr/100; an unknown schedule is refused."""
    import math

    from nesp_s2l2.train.config import config_from_dict
    from nesp_s2l2.train.trainer import lr_at

    for schedule in ("exponential", "cosine"):
        c = config_from_dict({"train": {"lr": 1e-2, "lr_final": 1e-4, "lr_schedule": schedule}})
        assert math.isclose(lr_at(c, 0.0, 10), 1e-2)
        assert math.isclose(lr_at(c, 1.0, 10), 1e-4)
        assert math.isclose(lr_at(c, 2.0, 10), 1e-4)
    assert math.isclose(lr_at(c, 0.5, 10), 0.5 * (1e-2 + 1e-4))
    e = config_from_dict({"train": {"lr": 1e-2, "lr_final": 1e-4}})
    assert math.isclose(lr_at(e, 0.5, 10), 1e-3)
    w = config_from_dict({"train": {"lr": 1e-2, "lr_final": 1e-2, "lr_warmup_steps": 100}})
    assert math.isclose(lr_at(w, 0.0, 0), 1e-4)
    assert math.isclose(lr_at(w, 0.0, 50), 1e-2 * (0.01 + 0.99 * 0.5))
    assert math.isclose(lr_at(w, 0.0, 100), 1e-2)
    with pytest.raises(ValueError, match="lr_schedule"):
        config_from_dict({"train": {"lr_schedule": "step"}})
