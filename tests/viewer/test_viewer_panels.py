"""The viewer's panel image: rows, the difference of two runs, the Duff-plane overlay."""

from __future__ import annotations

import math

import numpy as np
import torch

from nesp_s2l2 import viz
from nesp_s2l2.data.poses import look_at
from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.types import View
from nesp_s2l2.viewer.panels import SEAM_COLOUR, difference_panel, frame_image, seam_boundary


def _directions(elevation_deg: float, size: int = 16) -> torch.Tensor:
    el = math.radians(elevation_deg)
    target = torch.tensor([-math.cos(el), 0.0, math.sin(el)], dtype=torch.float64)
    view = View("v", look_at(torch.zeros(3, dtype=torch.float64), target).float(), size, size, 0.7)
    return view_rays(view).directions.reshape(size, size, 3)


def _linear(angle: torch.Tensor, dop: float = 0.5) -> torch.Tensor:
    """(H, W, 1, 4) linearly polarized Stokes, s0 = 1, AoLP ``angle``."""
    s = torch.stack(
        (
            torch.ones_like(angle),
            dop * torch.cos(2 * angle),
            dop * torch.sin(2 * angle),
            torch.zeros_like(angle),
        ),
        -1,
    )
    return s.unsqueeze(-2)


def test_level_camera_seam_is_the_horizontal_midline_and_a_raised_one_has_none():
    edge = seam_boundary(_directions(0.0), 64, 64)
    rows = np.nonzero(edge.any(1))[0]
    assert rows.tolist() == [32] and edge[32].all()  # between render rows 7 and 8, ×4
    assert not seam_boundary(_directions(60.0), 64, 64).any()  # all rays above the plane


def test_difference_of_equal_images_is_neutral_and_aolp_wraps():
    angle = torch.full((4, 4), math.radians(89.0))
    a = _linear(angle)
    neutral = viz.diverging_image(np.zeros((4, 4)))
    same = difference_panel(a, a, gap=0)
    assert (same == np.tile(neutral, (1, 5, 1))).all()
    # AoLP 89° against −89°: 2° apart (a period of 180°), not 178°
    b = _linear(torch.full((4, 4), math.radians(-89.0)))
    aolp_panel = difference_panel(a, b, gap=0)[:, 8:12]
    expected = viz.diverging_image(np.full((4, 4), math.radians(-2.0)), 0.5 * math.pi)
    assert np.abs(aolp_panel.astype(int) - expected.astype(int)).max() <= 1


def test_frame_rows_and_seam_overlay():
    d = _directions(0.0, 8)
    stokes = _linear(torch.zeros(8, 8))
    rendered = [{"stokes": stokes, "directions": d}] * 2
    gt = View("gt", torch.eye(4), 8, 8, 0.7, stokes=stokes)
    image = frame_image(rendered, gt, seam=False, panel_height=32, gap=2)
    assert image.shape == (4 * 32 + 3 * 2, 5 * 32 + 4 * 2, 3)  # two runs, difference, truth
    with_seam = frame_image(rendered, gt, seam=True, panel_height=32, gap=2)
    changed = (with_seam != image).any(-1)
    rows = np.nonzero(changed.any(1))[0]
    # the boundary row (16) of each run's and the difference's panels, not the truth's
    assert rows.tolist() == [16, 16 + 34, 16 + 68]
    assert (with_seam[changed] == SEAM_COLOUR).all()
    assert frame_image(rendered[:1], None, panel_height=32).shape == (32, 5 * 32 + 8, 3)
