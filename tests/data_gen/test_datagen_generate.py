"""End to end: the tiny preset through the CLI, the output layout, resume and refusals."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import torch
import yaml

from data_gen.cli import main, resolve_config
from data_gen.config import load_dataset_config, parse_config
from data_gen.dataset import generate
from nesp_s2l2.data import load_dataset, split_rays
from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.io.exr import read_exr_channels, stokes_channel_names
from nesp_s2l2.train.config import DataConfig

pytestmark = pytest.mark.mitsuba


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny preset generated with the CLI defaults (variant auto)."""
    out = tmp_path_factory.mktemp("tiny") / "ds"
    assert main(["--config", "tiny", "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.slow
def test_tiny_layout(tiny):
    doc = json.loads((tiny / "transforms.json").read_text())
    cfg = load_dataset_config(resolve_config("tiny"))
    n_views = sum(g.count for g in cfg.cameras.groups)
    assert len(doc["frames"]) == n_views == 9
    assert doc["stokes_frame"] == "mitsuba_camera"
    assert (doc["w"], doc["h"]) == (24, 24)
    assert doc["mitsuba"]["variant"].endswith("_spectral_polarized")
    assert doc["mitsuba"]["version"].startswith("3.")
    assert np.asarray(doc["scene_bbox"]).shape == (2, 3)
    assert doc["world_pose"]["rotation"] == np.eye(3).tolist()
    for frame in doc["frames"]:
        path = tiny / frame["file_path"]
        assert not frame["file_path"].startswith("/") and path.is_file()
        names = set(read_exr_channels(path))
        assert set(stokes_channel_names()) <= names
        assert (tiny / "previews" / f"{path.stem}.png").is_file()
        assert np.asarray(frame["transform_matrix"]).shape == (4, 4)
    assert not [p for p in tiny.rglob("*.tmp*")]
    # The resolved config written beside the data reads back into the same config.
    again = load_dataset_config(tiny / "dataset_config.yaml")
    assert again.to_yaml_dict() == cfg.to_yaml_dict()


@pytest.mark.slow
def test_tiny_loads_into_rays(tiny):
    ds = load_dataset(tiny)
    assert {k: len(v) for k, v in ds.splits.items()} == {"train": 6, "val": 1, "test": 2}
    assert ds.channels == ["R", "G", "B"]
    bundle = split_rays(ds, "train")
    assert bundle.stokes.shape == (6 * 24 * 24, 3, 4)
    s = bundle.stokes.to(torch.float64)
    # spectral -> sRGB can dip a hair below zero in saturated colours
    assert bool(torch.isfinite(s).all()) and float(s[..., 0].min()) > -1e-3
    # physically valid up to Monte-Carlo noise, and strongly polarized somewhere (the sky)
    dop = torch.linalg.vector_norm(s[..., 1:], dim=-1) / s[..., 0].clamp_min(1e-9)
    assert float(dop.quantile(0.99)) < 1.01 and float(dop.max()) > 0.9


@pytest.mark.slow
def test_refuses_non_empty_out_and_resumes(tmp_path, make_config, capsys):
    cfg_dict = make_config(
        cameras={
            "target": [0, 0, 1],
            "radius": 4.0,
            "groups": [{"split": "train", "placement": "orbit", "count": 3}],
        }
    )
    cfg = parse_config(cfg_dict, "resume.yaml")
    out = tmp_path / "ds"
    first = generate(cfg, out, progress=False)
    assert first.views_rendered == 3
    with pytest.raises(ValueError, match="not empty"):
        generate(cfg, out, progress=False)
    # an interrupted run: one view and transforms.json missing
    kept = out / "train" / "train_000.exr"
    stamp = kept.stat().st_mtime_ns
    (out / "train" / "train_002.exr").unlink()
    (out / "transforms.json").unlink()
    again = generate(cfg, out, resume=True, progress=False)
    assert again.views_rendered == 1 and kept.stat().st_mtime_ns == stamp
    assert len(load_dataset(out).splits["train"]) == 3
    # resuming with other settings is refused; --overwrite starts again
    other = parse_config({**cfg_dict, "render": {**cfg_dict["render"], "spp": 3}}, "x.yaml")
    with pytest.raises(ValueError, match="--resume: .* was made from other settings"):
        generate(other, out, resume=True, progress=False)
    assert generate(other, out, overwrite=True, progress=False).views_rendered == 3
    # the CLI reports the same refusals as errors (exit code 2)
    code = main(["--config", "tiny", "--out", str(out), "--quiet"])
    assert code == 2 and "not empty" in capsys.readouterr().err


@pytest.mark.slow
def test_check_and_training_refuse_a_dataset_of_other_settings(tiny, tmp_path, capsys, monkeypatch):
    """``nesp-datagen --check`` passes the folder it made and names why another config's
    settings (here only the spp) do not match; nesp-train's dataset step then refuses the
    stale folder instead of training on the old scene."""
    assert main(["--config", "tiny", "--out", str(tiny), "--check"]) == 0
    assert "up to date" in capsys.readouterr().out
    assert main(["--config", "tiny", "--out", str(tiny), "--check", "render.spp=3"]) == 1
    assert "other settings" in capsys.readouterr().out
    assert main(["--config", "tiny", "--out", str(tmp_path), "--check"]) == 1
    assert ".nesp_datagen.json" in capsys.readouterr().out

    # nesp-train's side reads the manifest, never nesp-datagen: no subprocess at all
    def no_subprocess(*args, **kwargs):
        raise AssertionError(f"prepare_dataset ran a subprocess: {args}")

    monkeypatch.setattr(subprocess, "run", no_subprocess)
    source = resolve_config("tiny")
    assert prepare_dataset(DataConfig(root=str(tiny), generate=str(source)))
    commented = tmp_path / "tiny_commented.yaml"  # same values, other comments and layout
    commented.write_text("# a comment\n" + yaml.safe_dump(yaml.safe_load(source.read_text())))
    assert prepare_dataset(DataConfig(root=str(tiny), generate=str(commented)))
    changed = tmp_path / "tiny_changed.yaml"
    doc = yaml.safe_load(source.read_text())
    doc["render"]["spp"] += 1
    changed.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError) as info:
        prepare_dataset(DataConfig(root=str(tiny), generate=str(changed)))
    message = str(info.value)
    assert "\n" not in message
    assert f"data.root = {str(tiny)!r} does not match data.generate = {str(changed)!r}" in message
    assert "was made from other settings" in message and f"Delete {tiny}" in message


def test_cli_help_lists_presets(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "tiny" in text and "singularity" in text and "--resume" in text


def test_cli_reports_config_errors(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: bad\nobjects:\n  - {shape: sphere, material: velvet}\n"
        "cameras: {groups: [{count: 1}]}\n"
    )
    assert main(["--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "objects[0].material" in err
    assert main(["--config", "no_such_preset", "--out", str(tmp_path / "o")]) == 2
    assert "presets" in capsys.readouterr().err


def _row_step(image: torch.Tensor, row: int) -> float:
    """Mean |change of (s1, s2)| between image rows ``row`` and ``row + 1``."""
    return float((image[row + 1, :, :, 1:3] - image[row, :, :, 1:3]).abs().mean())


@pytest.mark.slow
def test_tiny_has_the_duff_seam_at_the_horizon(tiny):
    """The design goal of the seam presets: level test cameras see strong polarization across
    the horizon, so the ground truth written in the Duff frame jumps at the image row where
    d_z changes sign, while in the camera frame it is smooth there."""
    from nesp_s2l2.data import view_rays
    from nesp_s2l2.frames import duff_frame, rotate_stokes

    ds = load_dataset(tiny)
    for view in ds.splits["test"]:
        rays = view_rays(view, torch.float64)
        h, w = view.height, view.width
        frames = rays.camera_frames
        duff = duff_frame(frames[..., 2])
        cam = rays.stokes.to(torch.float64)
        in_duff = rotate_stokes(cam, frames[:, None], duff[:, None]).reshape(h, w, -1, 4)
        cam = cam.reshape(h, w, -1, 4)
        dz = rays.directions[:, 2].reshape(h, w)[:, w // 2]
        (rows,) = torch.nonzero((dz[:-1] > 0) != (dz[1:] > 0), as_tuple=True)
        assert rows.tolist() == [h // 2 - 1]  # level camera: the seam is the middle row pair
        r = int(rows[0])

        # how much more the Duff-frame image steps between rows q, q+1 than the camera one
        excess = {q: _row_step(in_duff, q) - _row_step(cam, q) for q in range(r - 2, r + 3)}
        assert excess[r] > 0.1
        for q in (r - 2, r - 1, r + 1, r + 2):
            assert abs(excess[q]) < 0.3 * excess[r], (q, excess)


@pytest.mark.slow
def test_cli_world_pose_flag(tmp_path, capsys):
    out = tmp_path / "posed"
    assert (
        main(
            [
                "--config",
                "tiny",
                "--out",
                str(out),
                "--world-pose",
                "0,90,0",
                "--views",
                "1",
                "--res",
                "8",
                "--spp",
                "1",
                "--quiet",
                "--no-previews",
            ]
        )
        == 0
    )
    doc = json.loads((out / "transforms.json").read_text())
    assert doc["world_pose"]["euler_xyz_deg"] == [0.0, 90.0, 0.0]
    np.testing.assert_allclose(doc["world_up"], [1.0, 0.0, 0.0], atol=1e-12)  # Ry(90) z -> x
    assert not (out / "previews").exists() and doc["splits"] == {"train": 1, "val": 1, "test": 2}
    assert main(["--config", "tiny", "--out", str(tmp_path / "bad"), "--world-pose", "0,x"]) == 2
    assert "--world-pose" in capsys.readouterr().err


@pytest.mark.slow
def test_tiny_rewritten_in_nespof_layout_loads_the_same(tiny, tmp_path):
    """Our tiny dataset re-saved in NeSpoF's layout (per-split JSONs, './<split>/r_<i>' paths
    without extension, one folder per 'wavelength' with s0..s3 one-colour EXRs) loads into
    the same rays and targets."""
    from nesp_s2l2.io.exr import write_exr_channels

    ours = load_dataset(tiny)
    waves = {"R": "650", "G": "550", "B": "450"}
    root = tmp_path / "nespof"
    for split, views in ours.splits.items():
        frames = []
        for i, view in enumerate(views):
            for c, colour in enumerate(ours.channels):
                folder = root / waves[colour] / split
                folder.mkdir(parents=True, exist_ok=True)
                image = view.stokes[:, :, c].numpy()
                write_exr_channels(
                    folder / f"r_{i}.exr", {f"s{k}": image[:, :, k] for k in range(4)}
                )
            frames.append({"file_path": f"./{split}/r_{i}", "transform_matrix": view.c2w.tolist()})
        doc = {"camera_angle_x": ours.meta["camera_angle_x"], "frames": frames}
        (root / f"transforms_{split}.json").write_text(json.dumps(doc))
    theirs = load_dataset(root, channels=["650", "550", "450"])
    assert theirs.channels == ["650", "550", "450"]
    for split in ("train", "val", "test"):
        a, b = split_rays(ours, split), split_rays(theirs, split)
        torch.testing.assert_close(a.directions, b.directions)
        torch.testing.assert_close(a.camera_frames, b.camera_frames)
        torch.testing.assert_close(a.origins, b.origins)
        torch.testing.assert_close(a.stokes, b.stokes)


def test_group_spp_renders_its_views_at_their_own_spp(tmp_path, make_config):
    """Three views of one camera pose: a group at 1 spp, a group at 64 spp and the default
    render.spp = 64. The frames record their spp, and the 1-spp view is much farther from the
    64-spp default view than the other 64-spp view is (Monte-Carlo noise ∝ 1/√spp)."""
    cfg_dict = make_config(
        cameras={
            "target": [0, 0, 1],
            "radius": 4.0,
            "groups": [
                {"split": "train", "placement": "orbit", "azimuths_deg": [30], "spp": 1},
                {"split": "train", "placement": "orbit", "azimuths_deg": [30], "spp": 64},
                {"split": "test", "placement": "orbit", "azimuths_deg": [30]},
            ],
        }
    )
    cfg_dict["render"] = {**cfg_dict["render"], "spp": 64}
    out = tmp_path / "ds"
    generate(parse_config(cfg_dict, "spp.yaml"), out, progress=False)
    doc = json.loads((out / "transforms.json").read_text())
    assert [f["spp"] for f in doc["frames"]] == [1, 64, 64]
    names = stokes_channel_names(["R", "G", "B"])
    img = []
    for f in doc["frames"]:
        channels = read_exr_channels(out / f["file_path"])
        img.append(np.stack([channels[n] for n in names]))
    rms = [float(np.sqrt(np.mean((img[k] - img[2]) ** 2))) for k in (0, 1)]
    assert rms[0] > 3 * rms[1] > 0
