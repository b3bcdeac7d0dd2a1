"""Stokes EXR round trips, always by channel name."""

from __future__ import annotations

import numpy as np
import pytest

from nesp_s2l2.io.exr import (
    read_exr_channels,
    read_stokes_exr,
    read_stokes_exr_with_channels,
    stokes_channel_names,
    write_exr_channels,
    write_stokes_exr,
)


def _random_stokes(h: int = 5, w: int = 7, c: int = 3, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(h, w, c, 4)).astype(np.float32)


def test_round_trip_rgb(tmp_path):
    stokes = _random_stokes()
    path = tmp_path / "view.exr"
    write_stokes_exr(path, stokes)
    names = set(read_exr_channels(path))
    assert names == set(stokes_channel_names())
    np.testing.assert_array_equal(read_stokes_exr(path), stokes)


def test_read_is_by_name_not_position(tmp_path):
    """EXR sorts channel names; a file written in a scrambled order must read back the same."""
    stokes = _random_stokes(seed=1)
    channels = {f"S{k}.{c}": stokes[:, :, ci, k] for ci, c in enumerate("RGB") for k in range(4)}
    scrambled = dict(reversed(list(channels.items())))
    scrambled["A"] = np.ones(stokes.shape[:2], np.float32)
    scrambled["R"] = np.full(stokes.shape[:2], 7.0, np.float32)  # not S0.R
    path = tmp_path / "scrambled.exr"
    write_exr_channels(path, scrambled)
    np.testing.assert_array_equal(read_stokes_exr(path), stokes)
    # requesting a colour order permutes the colour axis
    bgr = read_stokes_exr(path, channels=["B", "G", "R"])
    np.testing.assert_array_equal(bgr, stokes[:, :, ::-1])


def test_one_colour_nespof_names(tmp_path):
    stokes = _random_stokes(c=1, seed=2)
    path = tmp_path / "r_0.exr"
    write_exr_channels(path, {f"s{k}": stokes[:, :, 0, k] for k in range(4)})
    image, colours = read_stokes_exr_with_channels(path)
    assert colours == [""]
    np.testing.assert_array_equal(image, stokes)


def test_wavelength_suffixes_sorted_numerically(tmp_path):
    stokes = _random_stokes(c=3, seed=3)
    waves = ["450", "550", "1000"]
    path = tmp_path / "spectral.exr"
    write_stokes_exr(path, stokes, channels=waves)
    image, colours = read_stokes_exr_with_channels(path)
    assert colours == waves  # 1000 after 550 (numeric, not string order)
    np.testing.assert_array_equal(image, stokes)


def test_half_precision(tmp_path):
    stokes = _random_stokes(seed=4)
    path = tmp_path / "half.exr"
    write_stokes_exr(path, stokes, half=True)
    np.testing.assert_allclose(read_stokes_exr(path), stokes, rtol=1e-3, atol=1e-3)


def test_missing_channel_is_named(tmp_path):
    stokes = _random_stokes(seed=5)
    channels = {f"S{k}.{c}": stokes[:, :, ci, k] for ci, c in enumerate("RGB") for k in range(4)}
    del channels["S2.G"]
    path = tmp_path / "broken.exr"
    write_exr_channels(path, channels)
    with pytest.raises(ValueError, match=r"S2\.G"):
        read_stokes_exr(path, channels=["R", "G", "B"])


def test_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match="H, W, C, 4"):
        write_stokes_exr(tmp_path / "x.exr", np.zeros((4, 4, 3)))
    with pytest.raises(ValueError, match="channels"):
        write_stokes_exr(tmp_path / "x.exr", np.zeros((4, 4, 2, 4)), channels=("R", "G", "B"))
    with pytest.raises(FileNotFoundError):
        read_stokes_exr(tmp_path / "absent.exr")
    (tmp_path / "junk.exr").write_text("not an exr")
    with pytest.raises(ValueError, match="junk.exr"):
        read_stokes_exr(tmp_path / "junk.exr")
    write_exr_channels(tmp_path / "rgb.exr", {"R": np.zeros((2, 2)), "G": np.zeros((2, 2))})
    with pytest.raises(ValueError, match="no Stokes channels"):
        read_stokes_exr(tmp_path / "rgb.exr")


def test_atomic_write_leaves_no_temporary(tmp_path):
    write_stokes_exr(tmp_path / "a.exr", _random_stokes())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.exr"]
