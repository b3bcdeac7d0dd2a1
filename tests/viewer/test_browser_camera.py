"""The browser camera (OpenCV axes, vertical field of view) ↔ dataset cameras."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from nesp_s2l2.data.poses import look_at
from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.types import View
from nesp_s2l2.viewer.browser_camera import camera_view, level_size, nearest_view, view_pose


def _view(eye, target=(0.0, 0.0, 0.0), width=20, height=12, fov_deg=50.0, name="v") -> View:
    c2w = look_at(torch.tensor(eye, dtype=torch.float64), torch.tensor(target)).float()
    return View(name, c2w, width, height, math.radians(fov_deg))


@pytest.mark.parametrize("eye", [(3.0, 0.5, 0.2), (-1.0, 2.0, 1.5), (0.3, -2.0, -0.7)])
def test_browser_camera_of_a_view_casts_the_same_rays(eye):
    """Wrong axis flips, a swapped horizontal/vertical field of view or a transposed
    rotation each change the rays of this non-square view."""
    view = _view(eye)
    rotation, position, fov_y = view_pose(view)
    # OpenCV axes: z forward (towards the target), y down (world z up here)
    assert rotation[:, 2] @ (-np.asarray(position)) > 0.99 * np.linalg.norm(position)
    assert rotation[2, 1] < 0
    again = camera_view(rotation, position, fov_y, view.width, view.height)
    a, b = view_rays(view), view_rays(again)
    torch.testing.assert_close(b.directions, a.directions, atol=1e-6, rtol=0)
    torch.testing.assert_close(b.camera_frames, a.camera_frames, atol=1e-6, rtol=0)
    torch.testing.assert_close(b.origins, a.origins, atol=1e-6, rtol=0)


def test_nearest_view_prefers_the_camera_looking_the_same_way():
    here = _view((3.0, 0.0, 0.0), name="looks_in")
    away = _view((3.2, 0.0, 0.0), target=(6.0, 0.0, 0.0), name="looks_out")
    views = [here, away, _view((0.0, 3.0, 0.0), name="side")]
    for i, v in enumerate(views):
        assert nearest_view(views, *view_pose(v)[:2]) == i
    # standing at the outward camera's place but looking in: the inward camera is nearer
    rotation, _, _ = view_pose(here)
    assert nearest_view(views, rotation, np.array([3.2, 0.0, 0.0])) == 0


@pytest.mark.parametrize(("pixels", "aspect"), [(32, 1.0), (32, 16 / 9), (64, 0.5)])
def test_level_size_keeps_pixel_count_and_aspect(pixels, aspect):
    w, h = level_size(pixels, aspect)
    assert abs(w * h - pixels**2) <= 0.06 * pixels**2
    assert abs(w / h - aspect) <= 0.06 * aspect
    with pytest.raises(ValueError, match="aspect"):
        level_size(pixels, 0.0)
