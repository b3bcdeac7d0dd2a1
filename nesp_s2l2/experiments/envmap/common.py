"""Helpers shared by the env-map figure reproductions: errors, timing, tables, panels, output.

Every figure module returns an :class:`EnvmapFigure` (its JSON payload and markdown text) and
draws a matplotlib ``Figure``; :func:`write_outputs` writes ``<name>.json``, ``<name>.md`` and
``envmap_<name>.png`` atomically. Nothing here imports pyplot (panels are drawn on given axes).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nesp_s2l2.envmap import load_polarsh
from nesp_s2l2.io.atomic import save_figure_atomic, write_json_atomic, write_text_atomic
from nesp_s2l2.viz import component_image

__all__ = [
    "SPONZA_PATTERN",
    "EnvmapFigure",
    "load_sponza",
    "rmse",
    "timed",
    "cube_seam_mask",
    "markdown_table",
    "signed_image",
    "stokes_ratio_image",
    "write_outputs",
]

#: The PSH Sponza cubemap vendored in the repository, relative to its root (``%d`` = 0..3).
SPONZA_PATTERN = "tests/assets/psh_envmaps/sponza_64_s%d.exr"


@dataclass
class EnvmapFigure:
    """A figure's numbers: ``payload`` (JSON-serializable) and ``text`` (markdown tables)."""

    payload: dict
    text: str
    arrays: dict[str, Any] = field(default_factory=dict, repr=False)
    """What the figure's plot draws (maps, views), keyed by the figure module."""


def load_sponza(pattern: str | Path) -> np.ndarray:
    """The PSH Sponza cubemap ``(6, 64, 64, 3, 4)`` from ``pattern`` (``%d`` = 0..3).

    Raises ``FileNotFoundError`` naming the missing files (all four Stokes components are
    required here, unlike :func:`~nesp_s2l2.envmap.load_polarsh`, which reads a missing s3 as 0).
    """
    pattern = str(pattern)
    if "%d" not in pattern:
        raise ValueError(f"Sponza pattern must contain %d (replaced by 0..3), got {pattern!r}")
    missing = [pattern % k for k in range(4) if not Path(pattern % k).is_file()]
    if missing:
        raise FileNotFoundError(
            f"PSH Sponza cubemap not found: missing {missing} (the repository vendors it as "
            f"{SPONZA_PATTERN})"
        )
    return load_polarsh(pattern)


def rmse(a: Any, b: Any, mask: Any | None = None) -> float:
    """Root-mean-square of ``a − b`` (float64), over ``mask`` (boolean, indexes ``a − b``)."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    if mask is not None:
        d = d[np.asarray(mask)]
    return float(np.sqrt(np.mean(d * d)))


def timed(fn: Callable[[], Any], repeat: int = 1) -> tuple[Any, float]:
    """(result, best wall time of ``repeat`` runs in seconds)."""
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return out, best


def cube_seam_mask(res: int, width: int = 2) -> np.ndarray:
    """``(6, res, res)`` True within ``width`` pixels of a face edge."""
    k = np.arange(res)
    near = (k < width) | (k >= res - width)
    return np.broadcast_to(near[None, :, None] | near[None, None, :], (6, res, res)).copy()


def markdown_table(header: list[str], rows: list[list[Any]]) -> str:
    """A markdown table; floats with 3 significant digits (scientific from 10⁴)."""

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.3e}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def _bare(ax: Any, title: str) -> None:
    ax.set_title(title, fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])


def signed_image(ax: Any, image: np.ndarray, scale: float, title: str) -> None:
    """A diverging-colormap image ``(H, W)`` of a signed quantity in [−scale, scale]."""
    ax.imshow(image, cmap="RdBu_r", vmin=-scale, vmax=scale, interpolation="nearest")
    _bare(ax, title)


def stokes_ratio_image(ax: Any, stokes: np.ndarray, k: int, title: str) -> None:
    """s_k / s0 of the channel-mean Stokes image ``(H, W, C, 4)``, in [−1, 1]
    (:func:`nesp_s2l2.viz.component_image`)."""
    ax.imshow(component_image(stokes, k), interpolation="nearest")
    _bare(ax, title)


def write_outputs(
    name: str,
    result: EnvmapFigure,
    fig: Any,
    results_dir: str | Path,
    figures_dir: str | Path,
    dpi: int = 110,
) -> list[Path]:
    """Write ``results_dir/<name>.{json,md}`` and ``figures_dir/envmap_<name>.png`` atomically,
    printing each path."""
    results_dir, figures_dir = Path(results_dir), Path(figures_dir)
    paths = [
        write_json_atomic(results_dir / f"{name}.json", result.payload),
        write_text_atomic(results_dir / f"{name}.md", result.text + "\n"),
        save_figure_atomic(fig, figures_dir / f"envmap_{name}.png", dpi=dpi),
    ]
    for path in paths:
        print(f"wrote {path}")
    return paths
