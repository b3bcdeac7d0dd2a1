"""io/manifest: one way to record and check "this output was made from these settings"."""

from __future__ import annotations

import json

from nesp_s2l2.io.manifest import fingerprint, mismatch, source_fingerprint, write_manifest


def test_fingerprint_ignores_key_order_and_sees_every_value():
    assert fingerprint({"a": 1, "b": [1, 2]}) == fingerprint({"b": [1, 2], "a": 1})
    assert fingerprint({"a": 1, "b": [1, 2]}) != fingerprint({"a": 1, "b": [2, 1]})
    assert fingerprint({"a": 1}) != fingerprint({"a": 1.5})


def test_mismatch_names_the_reason(tmp_path):
    path = tmp_path / "out" / ".manifest.json"
    assert mismatch(path, settings="x") == f"{path.parent} has no manifest .manifest.json"
    write_manifest(path, "tool", settings="abc")
    assert json.loads(path.read_text()) == {
        "generator": "tool",
        "fingerprints": {"settings": "abc"},
    }
    assert mismatch(path, settings="abc") is None
    assert mismatch(path, settings="abd") == (
        f"{path.parent} was made from other settings (its settings fingerprint is abc, "
        "expected abd)"
    )
    assert "records no source fingerprint" in mismatch(path, settings="abc", source="s")
    path.write_text("{truncated")
    assert "has a manifest .manifest.json of another format" in mismatch(path, settings="abc")
    path.write_text('{"fingerprint": "abc"}')  # an older format: no "fingerprints" table
    assert "has a manifest .manifest.json of another format" in mismatch(path, settings="abc")


def test_source_fingerprint_counts_values_and_overrides_not_comments(tmp_path):
    a, b, c = tmp_path / "a.yaml", tmp_path / "b.yaml", tmp_path / "c.yaml"
    a.write_text("render:\n  spp: 4\n  width: 8\n")
    b.write_text("# the same values\nrender: {width: 8,   spp: 4}  # flow style\n")
    c.write_text("render:\n  spp: 5\n  width: 8\n")
    assert source_fingerprint(a) == source_fingerprint(b)
    assert source_fingerprint(a) != source_fingerprint(c)
    assert source_fingerprint(a) != source_fingerprint(a, ["render.spp=5"])


def test_prepare_dataset_refuses_a_stale_datagen_folder_without_a_subprocess(tmp_path, monkeypatch):
    """The dataset step of nesp-train compares the folder's source fingerprint with the
    data.generate YAML as it reads now: a comment does not count, a changed value does; it
    never starts nesp-datagen on a folder that exists."""
    import subprocess

    import pytest

    from nesp_s2l2.data import prepare
    from nesp_s2l2.data.config import DataConfig
    from nesp_s2l2.io.manifest import DATASET_MANIFEST

    def no_subprocess(*args, **kwargs):
        raise AssertionError(f"a subprocess was started: {args}")

    monkeypatch.setattr(subprocess, "run", no_subprocess)
    monkeypatch.setattr(prepare, "load_dataset", lambda root, *a, **kw: ("loaded", root))
    monkeypatch.setattr(prepare, "as_training_set", lambda dataset, *a: dataset)
    yaml_path, root = tmp_path / "scene.yaml", tmp_path / "ds"
    yaml_path.write_text("render:\n  spp: 4\n")
    root.mkdir()
    (root / "transforms.json").write_text("{}")
    write_manifest(root / DATASET_MANIFEST, "nesp-datagen", source=source_fingerprint(yaml_path))
    data = DataConfig(root=str(root), generate=str(yaml_path))
    assert prepare.prepare_dataset(data) == ("loaded", root)
    yaml_path.write_text("# tuned later\nrender: {spp: 4}\n")
    assert prepare.prepare_dataset(data) == ("loaded", root)
    old = source_fingerprint(yaml_path)
    yaml_path.write_text("render:\n  spp: 8\n")
    with pytest.raises(ValueError) as info:
        prepare.prepare_dataset(data)
    assert str(info.value) == (
        f"data.root = {str(root)!r} does not match data.generate = {str(yaml_path)!r}: "
        f"{root} was made from other settings (its source fingerprint is {old}, expected "
        f"{source_fingerprint(yaml_path)}). Delete {root} to generate it again, or set "
        "data.root to another folder"
    )
