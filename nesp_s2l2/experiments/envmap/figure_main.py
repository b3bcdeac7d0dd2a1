"""The one ``main`` of the env-map figure scripts (``scripts/envmap_fig8.py`` …
``envmap_fig12.py``): parse the script's arguments, compute the figure, print its tables,
draw it, and write ``results/envmap/<name>.{json,md}`` and ``docs/figures/envmap_<name>.png``
under the repository (:func:`~nesp_s2l2.experiments.envmap.common.write_outputs`)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from nesp_s2l2.experiments.envmap.common import EnvmapFigure, write_outputs

__all__ = ["figure_main"]


def figure_main(
    name: str,
    description: str | None,
    arguments: Callable[[argparse.ArgumentParser], None],
    run: Callable[[argparse.Namespace], EnvmapFigure],
    plot: Callable[[EnvmapFigure], Any],
    repo: str | Path,
    argv: list[str] | None = None,
) -> int:
    """Run one figure script; returns its exit status.

    Args:
        name: the figure's output name (``"fig8"``).
        description: the script's ``--help`` text (its docstring).
        arguments: adds the script's options to the parser.
        run: the parsed options → the figure's numbers (e.g. ``run_fig8`` on its sources).
        plot: the figure's numbers → a matplotlib ``Figure`` (e.g. ``plot_fig8``).
        repo: the repository root the outputs are written under.
    """
    parser = argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    arguments(parser)
    args = parser.parse_args(argv)
    result = run(args)
    print(result.text)
    fig = plot(result)
    write_outputs(name, result, fig, Path(repo) / "results/envmap", Path(repo) / "docs/figures")
    return 0
