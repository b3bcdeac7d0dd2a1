"""Sweep specs (validation, expansion) and a micro sweep that resumes."""

from __future__ import annotations

import csv
import json
import os

import pytest
import yaml

from nesp_s2l2.experiments.sweep import (
    RESULT_COLUMNS,
    expand_points,
    load_sweep_spec,
    parse_sweep_spec,
    run_sweep,
)

REQUIRED = [
    "head",
    "width",
    "depth",
    "train_seconds",
    "flops_per_ray",
    "s0_psnr",
    "jump_score",
    "jump_excess",
]


def _write(tmp_path, values) -> str:
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(values))
    return str(path)


def test_unknown_keys_name_the_key_and_the_file(tmp_path):
    path = _write(tmp_path, {"name": "x", "grdi": {}})
    with pytest.raises(ValueError, match=r"spec\.yaml.*'grdi'"):
        load_sweep_spec(path)
    path = _write(tmp_path, {"scenes": {"a": {"source": "analytic", "sise": 3}}})
    with pytest.raises(ValueError, match=r"scenes\.a\.sise"):
        load_sweep_spec(path)
    with pytest.raises(ValueError, match="heads"):
        parse_sweep_spec({"heads": ["s2l2", "nope"]}, "t")
    with pytest.raises(ValueError, match="select_head"):
        parse_sweep_spec({"heads": ["duff"]}, "t")


def test_spec_types_and_section_semantics(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text("select_tolerance_db: 1e-1\nscenes:\n  a: {source: analytic}\n  b:\n")
    spec = load_sweep_spec(path)
    assert spec.select_tolerance_db == 0.1  # a float, though YAML 1.1 would read a string
    # A mapping of entries replaces the default {"default": ...} (no merge); null = defaults.
    assert list(spec.scenes) == ["a", "b"] and spec.scenes["b"].size == 32
    assert spec.source == str(path) and spec.heads == ["s2l2", "duff"]
    with pytest.raises(ValueError) as info:
        parse_sweep_spec({"scenes": {"a": {"size": "big"}}}, "t.yaml")
    assert str(info.value) == "t.yaml: scenes.a.size: expected int, got 'big'"
    with pytest.raises(ValueError, match=r"t\.yaml: seeds\[1\]: expected int, got 'x'"):
        parse_sweep_spec({"seeds": [0, "x"]}, "t.yaml")
    with pytest.raises(ValueError, match=r"t\.yaml: unknown key 'source'"):
        parse_sweep_spec({"source": "elsewhere"}, "t.yaml")  # set by code, not a YAML key


@pytest.mark.slow
def test_shipped_specs_validate_every_point():
    from nesp_s2l2.experiments.sweep.run import _point_config

    for name in os.listdir("configs/sweeps"):
        if name.endswith(".yaml"):
            spec = load_sweep_spec(os.path.join("configs/sweeps", name))
            points = expand_points(spec)
            assert len({p.point_id for p in points}) == len(points)
            for p in points:
                _point_config(spec, p)  # raises on a bad override


def test_expansion_is_the_cartesian_product_plus_extra_points():
    spec = parse_sweep_spec(
        {
            "heads": ["s2l2", "duff"],
            "grid": {"model.width": [8, 16], "train.steps": [3, 6, 9]},
            "points": [{"model.width": 32}, {"model.width": 8, "train.steps": 3}],
            "seeds": [0, 1],
        },
        "t",
    )
    points = expand_points(spec)
    # 2 heads x (6 grid + 1 new extra; the other extra duplicates the grid) x 2 seeds
    assert len(points) == 2 * 7 * 2
    assert len({p.point_id for p in points}) == len(points)
    p = points[0]
    assert p.overrides[-2:] == ['model.head="s2l2"', "train.seed=0"]


@pytest.mark.slow
def test_micro_sweep_writes_results_and_skips_finished_points(tmp_path):
    values = {
        "name": "micro",
        "heads": ["s2l2", "duff"],
        "overrides": [
            "train.max_seconds=null",
            "train.batch_rays=32",
            "train.steps=3",
            "train.checkpoint_every=0",
            "train.bare_mlp_every=0",
            "train.threads=1",
            "sampler.num_samples=8",
            "sampler.occupancy=false",
            "model.skip=null",
            "model.depth=1",
            "model.view_width=8",
            "model.background_width=8",
            "eval.max_views=1",
        ],
        "scenes": {"analytic": {"source": "analytic", "size": 6}},
        "grid": {"model.width": [8]},
        "flops_rays": 16,
    }
    spec = parse_sweep_spec(values, "micro")
    out = tmp_path / "sweep"
    rows = run_sweep(spec, out, progress=False)
    assert len(rows) == 2
    with open(out / "results.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        assert reader.fieldnames == RESULT_COLUMNS
        table = list(reader)
    assert {r["head"] for r in table} == {"s2l2", "duff"}
    for r in table:
        for key in REQUIRED:
            assert key in r
        assert float(r["flops_per_ray"]) > 0 and float(r["train_seconds"]) > 0
    by_head = {r["head"]: r for r in rows}
    for head, r in by_head.items():  # each row holds its own run's metrics
        run = json.loads((out / "points" / r["point_id"] / "metrics.json").read_text())
        assert run["head"] == head
        for key in ("s0_psnr", "stokes_psnr", "jump_score", "parameters", "train_seconds"):
            assert r[key] == run[key], (head, key)
    # The rows differ by head, as the heads do: S2L2 has 12 outputs per channel, Duff 4, so
    # the view branch's and the background's last layers (width 8 + bias) differ by
    # 3 · 8 outputs each ...
    assert by_head["s2l2"]["parameters"] - by_head["duff"]["parameters"] == 2 * 24 * (8 + 1)
    # ... and the Duff head's camera-frame (s1, s2) jump where the test views' rays cross
    # the world xy-plane (its frame flips there; the network is continuous), S2L2's do not.
    assert by_head["duff"]["jump_score"] > 5.0, by_head["duff"]["jump_score"]
    assert by_head["s2l2"]["jump_score"] < 2.0, by_head["s2l2"]["jump_score"]
    assert (out / "pareto.png").stat().st_size > 1000
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("points/*/point.json")}
    rows2 = run_sweep(spec, out, progress=False)
    assert [r["point_id"] for r in rows2] == [r["point_id"] for r in rows]
    assert {p: p.stat().st_mtime_ns for p in out.glob("points/*/point.json")} == stamps
