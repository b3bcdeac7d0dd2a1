"""The frame seam against the projected horizon, for moved cameras (paper Fig. 14).

The Duff frame field flips where the world propagation direction z = −d crosses the world
xy-plane. Which pixels those are depends only on the camera's ORIENTATION: in a pinhole
image they lie on the projected horizon line (the pixels whose ray has d_z = 0). So a Duff
model's seam stays put in the image when the camera translates (while the content moves),
and it turns with the camera when the camera rolls. The S2L2 head has no such line.

Tools: novel cameras (:func:`translate_view`, :func:`roll_view`) rendered through the
radiance-field renderer (:func:`nesp_s2l2.eval.views.render_view`), and seam measures
on a prediction alone (no ground truth is needed for a novel camera):

- :func:`row_step_profile` — mean vertical step |Δ(s1, s2)| across each row boundary;
- :func:`seam_line_angle` — angle of the line through the per-column largest vertical step,
  against :func:`horizon_line_angle`, the angle of the projected horizon;
- :func:`horizon_jump_score` — J of :class:`nesp_s2l2.eval.metrics.MetricAccumulator` with
  the prediction as its own reference: mean step across the horizon ÷ one pixel away.
"""

from __future__ import annotations

import math

import torch

from nesp_s2l2.data.rays import pixel_directions
from nesp_s2l2.data.types import View
from nesp_s2l2.eval.metrics import MetricAccumulator

__all__ = [
    "translate_view",
    "roll_view",
    "vertical_steps",
    "row_step_profile",
    "horizon_rows",
    "horizon_line_angle",
    "seam_line_angle",
    "horizon_jump_score",
    "opacity_centroid",
    "view_directions",
]


def translate_view(view: View, offset, name: str | None = None) -> View:
    """The camera moved by ``offset`` (world, ``(3,)``), same orientation; no image."""
    c2w = torch.as_tensor(view.c2w, dtype=torch.float64).clone()
    c2w[:3, 3] += torch.as_tensor(offset, dtype=torch.float64)
    return View(name or f"{view.name}_t", c2w.float(), view.width, view.height, view.fov_x)


def roll_view(view: View, degrees: float, name: str | None = None) -> View:
    """The camera rolled by ``degrees`` about its viewing axis (counter-clockwise as seen
    by the camera: its up vector turns towards its left); no image."""
    c2w = torch.as_tensor(view.c2w, dtype=torch.float64).clone()
    a = math.radians(degrees)
    right, up = c2w[:3, 0].clone(), c2w[:3, 1].clone()
    c2w[:3, 0] = math.cos(a) * right + math.sin(a) * up
    c2w[:3, 1] = -math.sin(a) * right + math.cos(a) * up
    return View(
        name or f"{view.name}_r{degrees:g}", c2w.float(), view.width, view.height, view.fov_x
    )


def vertical_steps(stokes: torch.Tensor) -> torch.Tensor:
    """``(H−1, W)`` |Δ(s1, s2)| between vertically adjacent pixels, mean over channels, of a
    ``(H, W, C, 4)`` camera-frame Stokes image."""
    lin = stokes[..., 1:3].double()
    return (lin[1:] - lin[:-1]).norm(dim=-1).mean(-1)


def row_step_profile(stokes: torch.Tensor) -> torch.Tensor:
    """``(H−1,)`` mean vertical step across each row boundary r | r+1."""
    return vertical_steps(stokes).mean(-1)


def horizon_rows(directions: torch.Tensor) -> torch.Tensor:
    """``(W,)`` per column: the row boundary r (between r and r+1) where the world ray
    direction's z changes sign (−1 where it does not), from ``(H, W, 3)`` directions."""
    up = directions[..., 2] >= 0
    change = up[1:] != up[:-1]  # (H−1, W)
    r = torch.argmax(change.to(torch.int64), dim=0)
    return torch.where(change.any(0), r, torch.full_like(r, -1))


def _fit_angle(cols: torch.Tensor, rows: torch.Tensor) -> float:
    """Angle (degrees) of the least-squares line row = a·col + b, in image coordinates with
    rows growing downwards: positive when the line rises to the right."""
    if cols.numel() < 2:
        return math.nan
    c = cols.double() - cols.double().mean()
    r = rows.double() - rows.double().mean()
    slope = float((c * r).sum() / (c * c).sum().clamp_min(1e-12))
    return -math.degrees(math.atan(slope))


def horizon_line_angle(directions: torch.Tensor) -> float:
    """Angle of the projected world horizon in the image (degrees, see :func:`_fit_angle`)."""
    rows = horizon_rows(directions)
    ok = rows >= 0
    cols = torch.arange(rows.shape[0])[ok]
    return _fit_angle(cols, rows[ok].double() + 0.5)


def seam_line_angle(
    stokes: torch.Tensor, directions: torch.Tensor | None = None, window: int | None = None
) -> float:
    """Angle of the line through each column's largest vertical step (degrees). With
    ``directions`` and ``window``, each column's search is limited to ``window`` rows around
    the horizon (a seam elsewhere would be a different artifact); columns without a horizon
    crossing are skipped then."""
    steps = vertical_steps(stokes)
    h1, w = steps.shape
    rows, cols = [], []
    ref = horizon_rows(directions) if directions is not None else None
    for j in range(w):
        col = steps[:, j]
        lo, hi = 0, h1
        if ref is not None and window is not None:
            if ref[j] < 0:
                continue
            lo, hi = max(0, int(ref[j]) - window), min(h1, int(ref[j]) + window + 1)
        rows.append(int(torch.argmax(col[lo:hi])) + lo + 0.5)
        cols.append(j)
    return _fit_angle(torch.tensor(cols), torch.tensor(rows))


def horizon_jump_score(stokes: torch.Tensor, directions: torch.Tensor) -> float | None:
    """J at the world horizon of a prediction alone (its own reference, see module doc)."""
    acc = MetricAccumulator()
    acc.add(stokes, stokes, directions)
    return acc.set_metrics("duff_plane")["jump_score"]


def opacity_centroid(opacity: torch.Tensor) -> tuple[float, float]:
    """(row, col) centroid of an ``(H, W)`` opacity image (where the content is)."""
    h, w = opacity.shape
    wsum = float(opacity.sum()) or 1.0
    rows = torch.arange(h, dtype=torch.float64)[:, None]
    cols = torch.arange(w, dtype=torch.float64)[None, :]
    op = opacity.double()
    return float((op * rows).sum()) / wsum, float((op * cols).sum()) / wsum


def view_directions(view: View) -> torch.Tensor:
    """``(H, W, 3)`` camera ray directions of a view (row 0 at the top)."""
    return pixel_directions(
        torch.as_tensor(view.c2w, dtype=torch.float64), view.width, view.height, view.fov_x
    )
