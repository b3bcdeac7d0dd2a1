"""EXR round trips (cross layout), the PSH reader, and the nesp-envmap CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nesp_s2l2.cli.envmap import main
from nesp_s2l2.envmap import (
    cube_to_cross,
    load_polarsh,
    read_envmap,
    resample,
    save_polarsh,
    sky_map,
    write_envmap,
)
from nesp_s2l2.io.exr import read_exr_channels, write_exr_channels


def test_envmap_exr_round_trip(tmp_path: Path) -> None:
    cube = sky_map("cubemap", 8).numpy().astype(np.float32)
    write_envmap(tmp_path / "c.exr", cube, "cubemap")
    channels = read_exr_channels(tmp_path / "c.exr")
    assert {f"S{k}.{c}" for k in range(4) for c in "RGB"} == set(channels)
    assert channels["S0.R"].shape == (24, 32)  # the 3×4 cross
    np.testing.assert_array_equal(read_envmap(tmp_path / "c.exr", "cubemap"), cube)
    eq = sky_map("equirect", 8).numpy().astype(np.float32)
    write_envmap(tmp_path / "e.exr", eq, "equirect")
    np.testing.assert_array_equal(read_envmap(tmp_path / "e.exr", "equirect"), eq)
    with pytest.raises(ValueError, match="equirect"):
        read_envmap(tmp_path / "c.exr", "equirect")


def test_load_polarsh_reads_psh_style_files(tmp_path: Path) -> None:
    cube = np.random.default_rng(0).normal(size=(6, 4, 4, 3, 4)).astype(np.float32)
    cross = cube_to_cross(cube)
    for k in range(4):
        write_exr_channels(
            tmp_path / f"m_s{k}.exr", {c: cross[:, :, i, k] for i, c in enumerate("RGB")}
        )
    np.testing.assert_array_equal(load_polarsh(tmp_path / "m_s%d.exr"), cube)
    (tmp_path / "m_s3.exr").unlink()  # a missing s3 means no circular polarization
    loaded = load_polarsh(str(tmp_path / "m_s%d.exr"))
    np.testing.assert_array_equal(loaded[..., :3], cube[..., :3])
    assert not loaded[..., 3].any()
    with pytest.raises(ValueError, match="%d"):
        load_polarsh(tmp_path / "m_s0.exr")
    save_polarsh(tmp_path / "w_s%d.exr", cube)
    np.testing.assert_array_equal(load_polarsh(tmp_path / "w_s%d.exr"), cube)
    with pytest.raises(FileNotFoundError, match="s0"):
        load_polarsh(tmp_path / "nope_s%d.exr")


def test_sponza_loads_as_documented(sponza: np.ndarray) -> None:
    assert sponza.shape == (6, 64, 64, 3, 4) and sponza.dtype == np.float32
    assert not sponza[..., 3].any()
    assert float(sponza[..., 0].min()) >= 0  # (the zero cells of the cross are not faces:
    # every face pixel's s0 is positive)
    dop = np.hypot(sponza[..., 1], sponza[..., 2]) / np.maximum(sponza[..., 0], 1e-12)
    assert float(dop[sponza[..., 0] > 0].max()) <= 1 + 1e-4


@pytest.mark.slow
def test_cli_convert_view_sky(tmp_path: Path, sponza_pattern: str) -> None:
    out = tmp_path / "eq.exr"
    rc = main(
        [
            "convert",
            "--in",
            sponza_pattern,
            "--from",
            "cubemap",
            "--to",
            "equirect",
            "--method",
            "s2l2_renorm",
            "--res",
            "32",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    eq = read_envmap(out, "equirect")
    ref = resample(load_polarsh(sponza_pattern), "cubemap", "equirect", 32, "s2l2_renorm")
    np.testing.assert_allclose(eq, ref, atol=1e-5)
    assert (
        main(["view", "--in", str(out), "--fmt", "equirect", "--out", str(tmp_path / "eq.png")])
        == 0
    )
    assert (tmp_path / "eq.png").stat().st_size > 0
    assert (
        main(
            [
                "view",
                "--in",
                sponza_pattern,
                "--fmt",
                "cubemap",
                "--out",
                str(tmp_path / "cube.png"),
                "--panels",
                "s0,aolp",
            ]
        )
        == 0
    )
    # Refuses to overwrite without --overwrite; clear errors for bad inputs.
    assert (
        main(
            [
                "convert",
                "--in",
                sponza_pattern,
                "--from",
                "cubemap",
                "--to",
                "equirect",
                "--res",
                "8",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    assert main(["sky", "--fmt", "cubemap", "--res", "8", "--out", str(tmp_path / "s.exr")]) == 0
    rc = main(
        [
            "convert",
            "--in",
            str(tmp_path / "s.exr"),
            "--from",
            "cubemap",
            "--to",
            "perspective",
            "--forward",
            "1,0,0.3",
            "--fov",
            "60",
            "--res",
            "12",
            "--height",
            "8",
            "--method",
            "psh",
            "--order",
            "4",
            "--out",
            str(tmp_path / "p.exr"),
        ]
    )
    assert rc == 0
    assert read_exr_channels(tmp_path / "p.exr")["S1.G"].shape == (8, 12)
    with pytest.raises(SystemExit):
        main(
            [
                "convert",
                "--in",
                "x.exr",
                "--from",
                "cubemap",
                "--to",
                "equirect",
                "--method",
                "nearest",
                "--res",
                "8",
                "--out",
                "y.exr",
            ]
        )
