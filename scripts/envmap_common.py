"""Shared helpers of the environment-map reproduction scripts (scripts/envmap_fig*.py)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from nesp_s2l2.envmap import load_polarsh
from nesp_s2l2.io.atomic import save_figure_atomic, write_text_atomic

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "results" / "envmap"
FIGURES = REPO / "docs" / "figures"

METHOD_LABELS = {
    "frame": "frame field",
    "s2l2": "S2L2",
    "s2l2_renorm": "S2L2 renorm.",
}


#: The PSH Sponza cubemap vendored as test data (BSD-3; provenance in its README.md).
SPONZA_PATTERN = REPO / "tests" / "assets" / "psh_envmaps" / "sponza_64_s%d.exr"


def sponza() -> np.ndarray:
    """The PSH Sponza cubemap ``(6, 64, 64, 3, 4)``."""
    return load_polarsh(SPONZA_PATTERN)


def rmse(a: Any, b: Any, mask: Any | None = None) -> float:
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
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.3e}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def write_results(name: str, payload: dict, table: str) -> None:
    """results/envmap/<name>.json and .md (atomic), and print the table."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    for suffix, text in ((".json", json.dumps(payload, indent=2)), (".md", table + "\n")):
        write_text_atomic(RESULTS / f"{name}{suffix}", text)
    print(table)


def save_figure(fig: Any, name: str, dpi: int = 110) -> Path:
    """docs/figures/<name>.png, atomically."""
    FIGURES.mkdir(parents=True, exist_ok=True)
    path = save_figure_atomic(fig, FIGURES / f"{name}.png", dpi=dpi)
    print(f"wrote {path} ({path.stat().st_size // 1024} KB)")
    return path


def signed_image(ax: Any, image: np.ndarray, scale: float, title: str) -> None:
    """A diverging-colormap image of a signed quantity in [−scale, scale]."""
    ax.imshow(image, cmap="RdBu_r", vmin=-scale, vmax=scale, interpolation="nearest")
    ax.set_title(title, fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
