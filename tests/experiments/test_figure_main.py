"""The shared main of the env-map figure scripts: options reach the figure, its tables are
printed, and its three outputs land under the repository root it is given."""

from __future__ import annotations

import json

import pytest

from nesp_s2l2.experiments.envmap.common import EnvmapFigure
from nesp_s2l2.experiments.envmap.figure_main import figure_main


def test_figure_main_parses_runs_plots_and_writes_under_the_repository(tmp_path, capsys):
    from matplotlib.figure import Figure

    def arguments(parser):
        parser.add_argument("--res", type=int, default=4)

    def run(args):
        return EnvmapFigure({"res": args.res}, f"| res |\n|---|\n| {args.res} |")

    def plot(result):
        fig = Figure(figsize=(1, 1))
        fig.add_subplot().plot([0, result.payload["res"]])
        return fig

    assert figure_main("figX", "Fig. X.", arguments, run, plot, tmp_path, ["--res", "7"]) == 0
    assert json.loads((tmp_path / "results/envmap/figX.json").read_text()) == {"res": 7}
    assert (tmp_path / "results/envmap/figX.md").read_text() == "| res |\n|---|\n| 7 |\n"
    assert (tmp_path / "docs/figures/envmap_figX.png").read_bytes()[:4] == b"\x89PNG"
    assert "| 7 |" in capsys.readouterr().out
    with pytest.raises(SystemExit):  # a bad option is argparse's usage error
        figure_main("figX", "Fig. X.", arguments, run, plot, tmp_path, ["--res", "x"])
