"""The Duff seam is a property of the camera's orientation, not of the scene.

A head whose network output is the same at every pixel is the limit of a smooth network:
in the Duff frame field that constant output turns into camera-frame Stokes that jump
across the projected horizon (pixels whose ray has d_z = 0); in S2L2 it is continuous.
"""

from __future__ import annotations

import math

import pytest
import torch

from nesp_s2l2.data.poses import look_at
from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.types import View
from nesp_s2l2.eval.horizon_seam import (
    horizon_jump_score,
    horizon_line_angle,
    horizon_rows,
    roll_view,
    seam_line_angle,
    translate_view,
)
from nesp_s2l2.fields.heads import build_head

SIZE = 48


def _base_view(azimuth_deg: float = 30.0) -> View:
    a = math.radians(azimuth_deg)
    pos = torch.tensor([4 * math.cos(a), 4 * math.sin(a), 1.0], dtype=torch.float64)
    c2w = look_at(pos, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64))
    return View("base", c2w.float(), SIZE, SIZE, math.radians(40.0))


def _constant_render(head_name: str, view: View) -> tuple[torch.Tensor, torch.Tensor]:
    head = build_head(head_name, channels=1)
    g = torch.Generator().manual_seed(0)
    raw = torch.randn(head.num_outputs, generator=g, dtype=torch.float64)
    raw[1:] = raw[1:] * 3  # strongly polarized
    rays = view_rays(view, torch.float64)
    z = -rays.directions
    stokes = head(raw.expand(len(rays), -1), z, rays.camera_frames)
    return stokes.reshape(SIZE, SIZE, 1, 4), rays.directions.reshape(SIZE, SIZE, 3)


def test_level_camera_horizon_is_the_middle_row_and_translation_keeps_it():
    base = _base_view()
    rows = horizon_rows(_constant_render("s2l2", base)[1])
    assert bool((rows == SIZE // 2 - 1).all())
    for offset in ([0.0, 0.0, 0.4], [0.3, -0.5, 0.0]):
        moved = translate_view(base, offset)
        assert torch.equal(horizon_rows(_constant_render("s2l2", moved)[1]), rows)


@pytest.mark.parametrize("roll", [0.0, 12.0, 25.0])
def test_duff_seam_follows_the_horizon_and_s2l2_has_none(roll):
    view = roll_view(_base_view(), roll)
    for offset in ([0.0, 0.0, 0.0], [0.0, 0.0, -0.3]):
        v = translate_view(view, offset)
        duff, dirs = _constant_render("duff_linear", v)
        s2l2, _ = _constant_render("s2l2", v)
        horizon = horizon_line_angle(dirs)
        # Rolling the camera by r degrees turns the projected horizon by -r (image y down).
        assert abs(horizon + roll) < 2.0
        assert horizon_jump_score(duff, dirs) > 3.0
        assert abs(seam_line_angle(duff, dirs, window=3) - horizon) < 2.0
        assert horizon_jump_score(s2l2, dirs) < 1.3
