"""Mitsuba-rendered cube faces follow our cubemap conventions (image orientation, frames)."""

from __future__ import annotations

import numpy as np
import pytest

from data_gen.envmap_render import render_cubemap
from nesp_s2l2.envmap.analysis import seam_step_ratio

pytest.importorskip("mitsuba")


@pytest.mark.slow
@pytest.mark.mitsuba
def test_rendered_cube_is_continuous_across_seams() -> None:
    """Six 90° Mitsuba renders with our face cameras tile the sphere seamlessly.

    s0 and the S2L2 parameters step across the face seams about as much as one pixel away
    (they would not if a face were mirrored or transposed, i.e. our image orientation did
    not match Mitsuba's), while the per-face camera-frame (s1, s2) jump.
    """
    cube, _ = render_cubemap(32, 16)
    assert cube.shape == (6, 32, 32, 3, 4)
    ratio = seam_step_ratio(cube)
    flipped = seam_step_ratio(np.ascontiguousarray(cube[:, :, ::-1]))["s0"]
    transposed = seam_step_ratio(np.ascontiguousarray(cube.transpose(0, 2, 1, 3, 4)))["s0"]
    assert ratio["s0"] < 1.6, ratio
    assert flipped > 1.3 * ratio["s0"] and transposed > 1.3 * ratio["s0"]
    assert ratio["r"] < 1.6 and ratio["s12"] > 2.5, ratio
