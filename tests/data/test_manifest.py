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
    assert (
        mismatch(path, settings="abc") == f"{path.parent} has an unreadable manifest .manifest.json"
    )


def test_source_fingerprint_counts_values_and_overrides_not_comments(tmp_path):
    a, b, c = tmp_path / "a.yaml", tmp_path / "b.yaml", tmp_path / "c.yaml"
    a.write_text("render:\n  spp: 4\n  width: 8\n")
    b.write_text("# the same values\nrender: {width: 8,   spp: 4}  # flow style\n")
    c.write_text("render:\n  spp: 5\n  width: 8\n")
    assert source_fingerprint(a) == source_fingerprint(b)
    assert source_fingerprint(a) != source_fingerprint(c)
    assert source_fingerprint(a) != source_fingerprint(a, ["render.spp=5"])
