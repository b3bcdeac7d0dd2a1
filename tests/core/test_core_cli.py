"""``nesp-s2l2 demo`` and the benchmark script, run in-process on tiny sizes."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import torch

from nesp_s2l2.cli import demo

REPO = Path(__file__).resolve().parents[2]


def test_demo_writes_figures_and_tables(tmp_path, capsys):
    out = tmp_path / "demo"
    assert demo.main(["demo", "--out", str(out), "--poses", "200", "--samples", "100"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["demo.md", "fig5.png", "fig5_jumps.md", "fig6c.md", "fig6c.png"]
    printed = capsys.readouterr().out
    summary = (out / "demo.md").read_text()
    assert summary in printed
    assert "| 90° | S2L2 | 0.728553 |" in summary  # cos⁴(22.5°), pose-independent
    assert "20×10 world poses" in summary


def test_pose_grid_splits_like_the_paper():
    assert demo._pose_grid(20000) == (200, 100)
    assert demo._pose_grid(1) == (1, 1)


@pytest.mark.parametrize(
    "argv",
    [
        ["demo", "--poses", "0"],
        ["demo", "--poses", "many"],
        ["demo", "--delta", "nan-ish"],
        ["frobnicate"],
        [],
    ],
)
def test_bad_arguments_exit_with_usage_error(argv, capsys):
    with pytest.raises(SystemExit) as info:
        demo.main(argv)
    assert info.value.code == 2
    assert "usage: nesp-s2l2" in capsys.readouterr().err


def test_out_of_range_values_are_rejected(tmp_path, capsys):
    assert demo.main(["demo", "--out", str(tmp_path), "--delta", "200"]) == 2
    assert "--delta" in capsys.readouterr().err
    assert demo.main(["demo", "--out", str(tmp_path), "--samples", "1"]) == 2
    assert not list(tmp_path.iterdir())  # nothing written on a usage error


def test_help_explains_outputs(capsys):
    with pytest.raises(SystemExit) as info:
        demo.main(["demo", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for word in ("--out", "--poses", "fig5.png", "fig6c.md", "results/demo"):
        assert word in text


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bench_script_reports_a_ratio(tmp_path, capsys):
    bench = _load_script("bench_s2l2")
    best = bench.benchmark(2000, torch.float32, torch.device("cpu"), repeats=1)
    for key in ("round_trip", "round_trip_validated", "rotate", "rotate_validated", "ratio"):
        assert best[key] > 0
    assert bench.main(["--rays", "2000", "--repeats", "1", "--out", str(tmp_path)]) == 0
    assert "ratio round trip / rotation" in capsys.readouterr().out
    payload = json.loads((tmp_path / "bench_s2l2.json").read_text())
    assert payload["rays"] == 2000 and payload["ratio"] > 0


@pytest.mark.parametrize("name", ["fig5", "fig6c"])
def test_figure_scripts_run(name, tmp_path, capsys):
    script = _load_script(name)
    args = ["--out", str(tmp_path)]
    args += ["--samples", "50"] if name == "fig5" else ["--dirs", "4", "--angles", "3"]
    assert script.main(args) == 0
    assert (tmp_path / f"{name}.png").exists()
    assert "S2L2" in capsys.readouterr().out
