"""nesp_s2l2.viz: colours of known Stokes vectors, panel layout, file writers."""

from __future__ import annotations

import math

import imageio.v3 as iio
import numpy as np
import pytest
import torch

from nesp_s2l2 import viz


def _uniform(s, h=3, w=4, c=3):
    return np.broadcast_to(np.asarray(s, dtype=np.float64), (h, w, c, 4)).copy()


def test_aolp_hue_follows_angle_and_dop_sets_brightness():
    # AoLP psi: s = (1, cos 2psi, sin 2psi, 0); hue = psi / pi
    import matplotlib.colors

    for psi in (0.1, 0.7, 1.4, 2.5):
        image = viz.aolp_image(_uniform([1, math.cos(2 * psi), math.sin(2 * psi), 0]))
        hsv = matplotlib.colors.rgb_to_hsv(image[0, 0] / 255.0)
        assert hsv[0] == pytest.approx((psi % math.pi) / math.pi, abs=0.01)
        assert hsv[2] == pytest.approx(1.0, abs=0.01)
    dark = viz.aolp_image(_uniform([1, 0, 0, 0]))
    assert int(dark.max()) == 0  # unpolarized -> black
    half = viz.aolp_image(_uniform([1, 0.5, 0, 0]))
    assert half.max() == pytest.approx(128, abs=1)


def test_dop_and_components():
    full = viz.dop_image(_uniform([1, 0, 0, 1]))
    none = viz.dop_image(_uniform([1, 0, 0, 0]))
    assert full.mean() > none.mean()
    pos = viz.component_image(_uniform([1, 0.9, 0, 0]), 1)
    neg = viz.component_image(_uniform([1, -0.9, 0, 0]), 1)
    zero = viz.component_image(_uniform([1, 0.0, 0, 0]), 1)
    assert pos[0, 0, 0] > pos[0, 0, 2] and neg[0, 0, 2] > neg[0, 0, 0]  # red +, blue -
    assert zero.min() > 230  # white at 0
    with pytest.raises(ValueError, match="k"):
        viz.component_image(_uniform([1, 0, 0, 0]), 0)


def test_s0_tonemap_and_panel_shapes():
    rng = np.random.default_rng(0)
    stokes = torch.tensor(rng.uniform(0.1, 2.0, size=(6, 5, 3, 4)))
    s0 = viz.s0_image(stokes)
    assert s0.shape == (6, 5, 3) and s0.dtype == np.uint8
    grey = viz.s0_image(np.ones((2, 2, 1, 4)))
    assert (grey == grey[..., :1]).all()
    panel = viz.stokes_panel(stokes, upscale=2, gap=3)
    assert panel.shape == (12, 5 * 10 + 4 * 3, 3)
    with pytest.raises(ValueError, match="panels"):
        viz.stokes_panel(stokes, panels=("s0", "nope"))
    with pytest.raises(ValueError, match=r"\(H, W, C, 4\)"):
        viz.s0_image(np.ones((4, 4, 4)))


def test_png_and_gif_writers(tmp_path):
    stokes = np.ones((4, 6, 3, 4))
    viz.save_stokes_panel(tmp_path / "p.png", stokes)
    assert iio.imread(tmp_path / "p.png").shape == (4, 5 * 6 + 4 * 2, 3)
    frames = [np.full((8, 8, 3), 40 * i, np.uint8) for i in range(4)]
    viz.write_gif(tmp_path / "a.gif", frames, fps=5)
    assert iio.imread(tmp_path / "a.gif", index=None).shape[0] == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "p.png"]
    with pytest.raises(ValueError, match="one shape"):
        viz.write_gif(tmp_path / "b.gif", [frames[0], np.zeros((4, 4, 3), np.uint8)])
