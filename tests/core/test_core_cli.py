"""``nesp-s2l2 demo`` and the benchmark script, run in-process on tiny sizes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from nesp_s2l2.cli import demo
from nesp_s2l2.experiments.s2l2_cost import benchmark

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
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


def test_bench_script_reports_a_ratio(tmp_path, capsys, load_script):
    best = benchmark(2000, torch.float32, torch.device("cpu"), repeats=3)
    keys = ("round_trip", "round_trip_validated", "rotate", "rotate_validated")
    for key in keys:  # best seconds of each variant: real, finite timings
        assert 0 < best[key] < 60, (key, best[key])
    for key in ("ratio", "ratio_validated"):  # per-round time ratios: positive, finite
        assert 0 < best[key] < 1e4, (key, best[key])
    args = ["--rays", "2000", "--repeats", "1", "--out", str(tmp_path)]
    assert load_script("bench_s2l2").main(args) == 0
    printed = capsys.readouterr().out
    payload = json.loads((tmp_path / "bench_s2l2.json").read_text())
    assert payload["rays"] == 2000 and payload["dtype"] == "float32"
    assert set(keys) | {"ratio", "ratio_validated"} <= set(payload)
    # One round: the ratio is that round's time ratio, i.e. of the best times.
    assert payload["ratio"] == pytest.approx(payload["round_trip"] / payload["rotate"])
    # The printed report is the Markdown file and shows the JSON's numbers.
    table = (tmp_path / "bench_s2l2.md").read_text()
    assert table in printed
    assert f"ratio round trip / rotation (median over rounds): {payload['ratio']:.2f}×" in table
    for key in keys:
        ms, mrays = 1e3 * payload[key], 2000 / payload[key] / 1e6
        assert f"| {ms:.1f} | {mrays:.1f} |" in table, key


@pytest.mark.slow
def test_figure_scripts_write_the_experiments_results(tmp_path, capsys, load_script):
    import imageio.v3 as iio

    from nesp_s2l2.experiments.fig5 import jump_table, run_fig5
    from nesp_s2l2.experiments.fig6c import markdown_table, run_fig6c

    assert load_script("fig5").main(["--out", str(tmp_path / "fig5"), "--samples", "50"]) == 0
    table = (tmp_path / "fig5" / "fig5_jumps.md").read_text()
    result = run_fig5(50)
    assert table.strip() == jump_table(result).strip()
    assert table.strip() in capsys.readouterr().out
    # Duff jumps (by 2) on motion 1 only, θφ on motion 2 only; S2L2 moves by about a step.
    rows = {
        line.split("|")[1].strip(): [float(v) for v in line.split("|")[2:5]]
        for line in table.splitlines()
        if line.startswith("| 1 |") or line.startswith("| 2 |")
    }
    step = result.step
    assert rows["1"][0] < 1e-9 and rows["1"][1] == pytest.approx(2, abs=1e-6)
    assert rows["2"][0] == pytest.approx(2, abs=1e-6) and rows["2"][1] < 1e-9
    assert all(0.5 * step < r[2] < step for r in rows.values())

    args = ["--out", str(tmp_path / "fig6c"), "--dirs", "4", "--angles", "3", "--delta", "90"]
    assert load_script("fig6c").main(args) == 0
    table = (tmp_path / "fig6c" / "fig6c.md").read_text()
    assert table == markdown_table([run_fig6c(90.0, 4, 3)])
    assert table.strip() in capsys.readouterr().out
    assert "| 90° | S2L2 | 0.728553 |" in table  # cos⁴(22.5°), pose-independent
    for name in ("fig5/fig5.png", "fig6c/fig6c.png"):
        image = iio.imread(tmp_path / name)
        assert image.ndim == 3 and min(image.shape[:2]) > 100, name
        assert float(image[..., :3].std()) > 5  # a drawn figure, not a blank canvas
