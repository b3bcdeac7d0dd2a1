"""What the viewer shows for one camera: every run rendered there by
:func:`nesp_s2l2.eval.views.render_view` (the function nesp-render's images come from, with
the same chunking), laid out as rows of :func:`nesp_s2l2.viz.stokes_panel` panels
(s0 | DoP | AoLP | s1/s0 | s2/s0, the colour maps of nesp-render's PNGs):

1. one row per run;
2. with two runs, their difference: each panel's quantity of the first minus the second
   (:func:`nesp_s2l2.viz.diverging_image`: red where the first is larger; s0 relative to the
   brighter run's 99th percentile, AoLP wrapped to ±90°);
3. the ground truth of the nearest dataset view (at that view's own pose).

The seam overlay marks, on every panel, the pixel boundaries where the view's rays cross the
Duff plane: the world propagation direction's z changes sign (docs/conventions.md, Duff frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from nesp_s2l2 import viz
from nesp_s2l2.data.types import PolarDataset, View
from nesp_s2l2.eval.views import render_view
from nesp_s2l2.model.pipeline import PolarRadianceModel
from nesp_s2l2.stokes import aolp, degree_of_polarization, safe_divide

__all__ = [
    "ViewerRun",
    "render_runs",
    "difference_panel",
    "seam_boundary",
    "frame_image",
    "SEAM_COLOUR",
]

SEAM_COLOUR = np.array([0, 255, 0], dtype=np.uint8)


@dataclass
class ViewerRun:
    """One trained run the viewer shows: its name (the folder), model (eval mode), dataset."""

    name: str
    model: PolarRadianceModel
    dataset: PolarDataset

    def wavelength_range(self) -> tuple[float, float] | None:
        """(lowest, highest) trained wavelength in nm of a spectral model, else None."""
        if not self.model.spectral:
            return None
        bands = [float(w) for w in self.model.trained_wavelengths_nm.tolist()]
        return min(bands), max(bands)


def render_runs(
    runs: list[ViewerRun],
    view: View,
    chunk: int = 16384,
    device: torch.device | str = "cpu",
    wavelength_nm: float | None = None,
) -> list[dict[str, torch.Tensor]]:
    """:func:`render_view` of ``view`` for each run; spectral runs at ``wavelength_nm``
    (default: the middle of their trained range), the others at their own channels."""
    out = []
    for run in runs:
        lam = None
        if run.model.spectral:
            low, high = run.wavelength_range()
            lam = [0.5 * (low + high) if wavelength_nm is None else float(wavelength_nm)]
        out.append(render_view(run.model, view, chunk, device, wavelengths_nm=lam))
    return out


def _panel_quantities(stokes: torch.Tensor) -> dict[str, torch.Tensor]:
    """The five panels' scalar maps ``(H, W)`` of the channel-mean Stokes vector."""
    s = stokes.double().mean(dim=2)
    return {
        "s0": s[..., 0],
        "dop": degree_of_polarization(s),
        "aolp": aolp(s),
        "s1": safe_divide(s[..., 1], s[..., 0]),
        "s2": safe_divide(s[..., 2], s[..., 0]),
    }


def difference_panel(first: torch.Tensor, second: torch.Tensor, gap: int = 2) -> np.ndarray:
    """Side-by-side ``first − second`` of each panel quantity (``(H, W, C, 4)`` Stokes
    images of one camera), on a diverging colour map: ``(H, 5·W + 4·gap, 3)`` uint8."""
    a, b = _panel_quantities(first), _panel_quantities(second)
    peak = float(torch.quantile(torch.maximum(a["s0"], b["s0"]).flatten(), 0.99)) or 1.0
    images = []
    for key in viz.PANEL_ORDER:
        delta = a[key] - b[key]
        scale = 1.0
        if key == "s0":
            scale = peak
        elif key == "aolp":
            delta = torch.remainder(delta + 0.5 * math.pi, math.pi) - 0.5 * math.pi
            scale = 0.5 * math.pi
        images.append(viz.diverging_image(delta.numpy(), scale))
    spacer = np.full((images[0].shape[0], gap, 3), 255, dtype=np.uint8)
    parts = [images[0]]
    for im in images[1:]:
        parts += [spacer, im]
    return np.concatenate(parts, axis=1)


def seam_boundary(directions: torch.Tensor, height: int, width: int) -> np.ndarray:
    """``(height, width)`` bool: the display pixels on the boundary between render pixels
    whose rays (``directions`` ``(h, w, 3)``) lie on opposite sides of the Duff plane (world
    z of the direction changes sign), the render scaled to the display by nearest neighbour."""
    side = (directions[..., 2] > 0).numpy()
    h, w = side.shape
    rows = (np.arange(height) * h) // height
    cols = (np.arange(width) * w) // width
    big = side[rows][:, cols]
    edge = np.zeros_like(big)
    edge[1:] |= big[1:] != big[:-1]
    edge[:, 1:] |= big[:, 1:] != big[:, :-1]
    return edge


def _resize(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """Nearest-neighbour resize of an ``(h, w, 3)`` image."""
    rows = (np.arange(height) * image.shape[0]) // height
    cols = (np.arange(width) * image.shape[1]) // width
    return image[rows][:, cols]


def _panels(strip: np.ndarray, panel_w: int, gap: int) -> list[np.ndarray]:
    """Split a five-panel strip (``gap`` columns between panels) into its panels."""
    return [strip[:, i * (panel_w + gap) : i * (panel_w + gap) + panel_w] for i in range(5)]


def frame_image(
    rendered: list[dict[str, torch.Tensor]],
    ground_truth: View | None = None,
    seam: bool = False,
    panel_height: int = 128,
    gap: int = 2,
) -> np.ndarray:
    """The viewer's image: rows (see the module docstring) of five panels, each scaled by
    nearest neighbour to ``panel_height`` rows and the render's aspect; white gaps between
    panels and rows. ``rendered``: :func:`render_runs` of one camera. ``(H, W, 3)`` uint8."""
    stokes = [r["stokes"] for r in rendered]
    h, w = stokes[0].shape[:2]
    panel_w = max(1, round(panel_height * w / h))
    strips = [viz.stokes_panel(s, gap=gap) for s in stokes]
    if len(stokes) == 2 and stokes[0].shape == stokes[1].shape:
        strips.append(difference_panel(stokes[0], stokes[1], gap))
    rows = []
    for strip in strips:
        panels = [_resize(p, panel_height, panel_w) for p in _panels(strip, w, gap)]
        if seam:
            edge = seam_boundary(rendered[0]["directions"], panel_height, panel_w)
            for p in panels:
                p[edge] = SEAM_COLOUR
        rows.append(panels)
    if ground_truth is not None and ground_truth.stokes is not None:
        gt = np.asarray(ground_truth.stokes, dtype=np.float32)
        strip = viz.stokes_panel(gt, gap=gap)
        rows.append([_resize(p, panel_height, panel_w) for p in _panels(strip, gt.shape[1], gap)])
    vgap = np.full((panel_height, gap, 3), 255, dtype=np.uint8)
    lines = []
    for panels in rows:
        parts = [panels[0]]
        for p in panels[1:]:
            parts += [vgap, p]
        lines.append(np.concatenate(parts, axis=1))
    hgap = np.full((gap, lines[0].shape[1], 3), 255, dtype=np.uint8)
    out = [lines[0]]
    for line in lines[1:]:
        out += [hgap, line]
    return np.ascontiguousarray(np.concatenate(out, axis=0))
