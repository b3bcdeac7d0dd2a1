"""The env-map figure layer (nesp_s2l2.experiments.envmap): inputs, seam mask, Fig. 12 output."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from nesp_s2l2.cli._args import positive_int_list
from nesp_s2l2.envmap import save_polarsh, sky_map
from nesp_s2l2.experiments.envmap.common import cube_seam_mask, load_sponza, write_outputs
from nesp_s2l2.experiments.envmap.fig12 import plot_fig12, run_fig12


def test_load_sponza_names_a_missing_component(tmp_path) -> None:
    """All four files are required: a lost s3 is an error here (load_polarsh reads it as 0)."""
    cube = np.random.default_rng(0).uniform(0.1, 1.0, (6, 4, 4, 3, 4)).astype(np.float32)
    pattern = str(tmp_path / "map_s%d.exr")
    save_polarsh(pattern, cube)
    np.testing.assert_allclose(load_sponza(pattern), cube, rtol=1e-3)
    (tmp_path / "map_s3.exr").unlink()
    with pytest.raises(FileNotFoundError, match="map_s3.exr"):
        load_sponza(pattern)
    with pytest.raises(ValueError, match="%d"):
        load_sponza(tmp_path / "map_s0.exr")


def test_cube_seam_mask_is_the_border_of_each_face() -> None:
    res, width = 10, 2
    mask = cube_seam_mask(res, width)
    assert mask.shape == (6, res, res)
    assert int(mask.sum()) == 6 * (res * res - (res - 2 * width) ** 2)
    assert not mask[:, width : res - width, width : res - width].any()
    assert mask[:, :, :width].all() and mask[:, -width:, :].all()


def test_positive_int_list() -> None:
    assert positive_int_list("4,8, 16") == [4, 8, 16]
    for bad in ("4,,8", "0,4", "a", ""):
        with pytest.raises(argparse.ArgumentTypeError):
            positive_int_list(bad)


def test_fig12_sky_seams_and_outputs(tmp_path) -> None:
    """Fig. 12 on the analytic sky: the per-face (s1, s2) jump at the seams (many times the
    one-pixel-away spread), S2L2 does not; the payload is written and reads back."""
    result = run_fig12({"sky": sky_map("cubemap", 16)})
    stats = result.payload["sky"]
    s12_at, s12_away = stats["s12"]
    r_at, r_away = stats["r"]
    assert s12_at > 10 * s12_away
    assert 0.5 < r_at / r_away < 1.5
    paths = write_outputs("fig12", result, plot_fig12(result), tmp_path / "res", tmp_path / "fig")
    assert [p.name for p in paths] == ["fig12.json", "fig12.md", "envmap_fig12.png"]
    back = json.loads(paths[0].read_text())
    np.testing.assert_allclose(back["sky"]["s12"], stats["s12"])
    assert "| sky | S2L2 r1:10 |" in paths[1].read_text()
    assert paths[2].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
