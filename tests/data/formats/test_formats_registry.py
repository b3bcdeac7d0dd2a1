"""The format registry (nesp_s2l2.data.formats): one reader class per format with a typed
options schema; bad input (an unknown format, an unknown option, a bad option value, a
declared format the folder does not hold) is one line naming the bad thing and the format."""

from __future__ import annotations

import importlib
import inspect
import json
from pathlib import Path

import pytest

from nesp_s2l2.data import load_dataset
from nesp_s2l2.data.config import DataConfig
from nesp_s2l2.data.formats import DETECT_ORDER, FORMATS, READERS, reader_options
from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.io.manifest import DATASET_MANIFEST, source_fingerprint, write_manifest
from nesp_s2l2.train.config import load_config

REPO = Path(__file__).resolve().parents[3]
TINY = REPO / "configs/experiments/tiny.yaml"


@pytest.fixture
def ours(tmp_path: Path) -> Path:
    """A folder of our layout (cameras only: nothing here reads its images)."""
    frame = {
        "file_path": "train/a",
        "transform_matrix": [[1.0 * (i == j) for j in range(4)] for i in range(4)],
    }
    (tmp_path / "transforms.json").write_text(
        json.dumps({"camera_angle_x": 0.7, "frames": [frame]})
    )
    return tmp_path


def _one_line(info: pytest.ExceptionInfo) -> str:
    text = str(info.value)
    assert "\n" not in text, text
    return text


def test_registry_names_every_format_once_with_nesp_last():
    assert set(READERS) == set(FORMATS) == set(DETECT_ORDER)
    assert DETECT_ORDER[-1] == "nesp" and len(DETECT_ORDER) == len(set(DETECT_ORDER)) == 7
    for name, reader in READERS.items():
        assert reader.name == name
        assert callable(importlib.import_module(f"nesp_s2l2.data.formats.{name}_export").export)


@pytest.mark.parametrize("name", sorted(FORMATS))
def test_each_reader_takes_exactly_its_schemas_options_with_the_same_defaults(name):
    """The schema is what is validated, the read function what runs: they must not drift."""
    reader = READERS[name]
    params = inspect.signature(reader.read).parameters
    common = {"root", "channels", "load_images", "scene_bbox", "dtype", "options"}
    defaults = {k: p.default for k, p in params.items() if k not in common}
    schema = {k: f.default for k, f in reader.Options.model_fields.items()}
    if name == "nespof":  # the synthetic layout hands the transforms options on to nesp's read
        assert {k: v for k, v in schema.items() if k in defaults} == defaults
        assert set(schema) - set(defaults) == set(READERS["nesp"].Options.model_fields)
    else:
        assert defaults == schema


def test_unknown_format_is_one_line_naming_it(ours):
    with pytest.raises(ValueError) as info:
        load_dataset(ours, format="idr")
    assert _one_line(info).startswith("format: unknown dataset format 'idr' (known: 'auto'")
    with pytest.raises(ValueError) as info:
        load_config(TINY, ["data.format=idr"])
    assert "data.format: expected one of 'auto', 'pandora'" in _one_line(info)
    assert "got 'idr'" in str(info.value)


def test_unknown_option_key_is_one_line_naming_it_and_the_format(ours):
    with pytest.raises(ValueError) as info:
        load_dataset(ours, normalise=False)  # auto: checked by the detected format's schema
    assert _one_line(info).startswith("format 'nesp': unknown options ['normalise'] (known: ")
    with pytest.raises(ValueError) as info:
        load_config(TINY, ["data.format=pandora", "data.format_options.normalise=false"])
    assert _one_line(info).endswith(
        "data.format_options: format 'pandora': unknown options ['normalise'] "
        "(known: mask_background, normalize)"
    )
    with pytest.raises(ValueError) as info:  # data.format auto: checked once detected
        prepare_dataset(DataConfig(root=str(ours), format_options={"gamma": 2}))
    assert _one_line(info).startswith("format 'nesp': unknown options ['gamma']")


def test_bad_option_value_is_one_line_naming_key_value_and_format(ours):
    with pytest.raises(ValueError) as info:
        load_dataset(ours, format="nesp", image_key="raw")
    assert _one_line(info).startswith("format 'nesp': option image_key = 'raw': Input should be")
    with pytest.raises(ValueError) as info:
        load_config(TINY, ["data.format=nespof", "data.format_options.scale_factor=abc"])
    assert _one_line(info).endswith(
        "data.format_options: format 'nespof': option scale_factor = 'abc': Input should be a "
        "valid number, unable to parse string as a number"
    )
    assert reader_options("pandora", {"normalize": 0}).normalize is False
    assert load_config(TINY, ["data.format=pandora", "data.format_options.normalize=false"])


def test_declared_format_the_folder_does_not_hold_says_so_first(ours, tmp_path_factory):
    """Before the stale-fingerprint check against data.generate (the message it used to get)."""
    yaml_path = tmp_path_factory.mktemp("cfg") / "scene.yaml"
    yaml_path.write_text("render:\n  spp: 8\n")
    write_manifest(ours / DATASET_MANIFEST, "nesp-datagen", source="not-this-yaml")
    assert source_fingerprint(yaml_path) != "not-this-yaml"
    data = DataConfig(root=str(ours), format="pandora", generate=str(yaml_path))
    with pytest.raises(ValueError) as info:
        prepare_dataset(data)
    assert _one_line(info) == (
        f"data.format = 'pandora' does not match data.root = {str(ours)!r}: the folder holds "
        "no pandora layout (it holds 'nesp'; docs/formats.md)"
    )
    with pytest.raises(ValueError, match="does not match data.generate"):  # auto: stale, as before
        prepare_dataset(data.model_copy(update={"format": "auto"}))
