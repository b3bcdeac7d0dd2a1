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


# magma at 0, 0.5 and 1 (matplotlib's 256-entry table: entries 0, 128 and 255), as uint8.
MAGMA = {0.0: (0, 0, 4), 0.5: (183, 55, 121), 1.0: (252, 253, 191)}
# RdBu_r at −1, 0 and +1 (blue, near-white, red).
RDBU_R = {-1.0: (5, 48, 97), 0.0: (247, 246, 246), 1.0: (103, 0, 31)}


def _pixels(*stokes_per_channel):
    """A 1 × N image: pixel k has the per-channel Stokes vectors ``stokes_per_channel[k]``."""
    return np.asarray(stokes_per_channel, dtype=np.float64)[None]  # (1, N, C, 4)


def test_dop_colours_are_exact_for_dop_one_half_and_zero():
    image = viz.dop_image(
        _pixels(
            [[1, 0, 0, 1]] * 3,  # circular: DoP 1
            [[2, 1.2, -1.6, 0]] * 3,  # linear: DoP 1
            [[1.5, 0.9, 0, 0], [1.0, 0, 0, 0.8], [0.5, 0, 0, 0.4]],  # channel mean DoP 0.5
            [[4, 0, 2, 0], [1, 0, 0.5, 0], [1, 0, 0.5, 0]],  # DoP 0.5, every channel alike
            [[1, 0, 0, 0]] * 3,  # unpolarized
            [[0, 0, 0, 0]] * 3,  # no light: DoP 0 by convention
        )
    )
    expected = [MAGMA[1.0], MAGMA[1.0], MAGMA[0.5], MAGMA[0.5], MAGMA[0.0], MAGMA[0.0]]
    assert image.dtype == np.uint8 and image.shape == (1, 6, 3)
    assert [tuple(int(v) for v in px) for px in image[0]] == expected
    # The third pixel's channels have DoP 0.6, 0.8, 0.8: the panel shows the DoP of the
    # channel-mean Stokes vector, not the mean of the channels' DoPs.


def test_aolp_colours_are_exact():
    # AoLP 0, 45°, 90°, 135° at DoLP 1 → red, chartreuse, cyan, violet; DoLP ½ → half red.
    image = viz.aolp_image(
        _pixels([[1, 1, 0, 0]], [[1, 0, 1, 0]], [[1, -1, 0, 0]], [[1, 0, -1, 0]], [[2, 1, 0, 0]])
    )
    assert [tuple(int(v) for v in px) for px in image[0]] == [
        (255, 0, 0),
        (128, 255, 0),
        (0, 255, 255),
        (128, 0, 255),
        (128, 0, 0),
    ]


def test_component_colours_are_exact():
    stokes = _pixels([[2, 2, 0, 0]], [[2, 0, 0, 0]], [[2, -2, 0, 0]], [[0, 0, 0, 0]])
    image = viz.component_image(stokes, 1)
    assert [tuple(int(v) for v in px) for px in image[0]] == [
        RDBU_R[1.0],
        RDBU_R[0.0],
        RDBU_R[-1.0],
        RDBU_R[0.0],
    ]
    # unnormalized: s_k itself, the 99th percentile of |s_k| at the ends of the colormap
    raw = viz.component_image(stokes, 1, normalize=False, scale=2.0)
    assert tuple(int(v) for v in raw[0, 0]) == RDBU_R[1.0]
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
