"""``nesp-capture``: raw DoFP frames → Stokes EXRs, masks, COLMAP poses, transforms.json.

Bad input gives one line and leaves nothing behind; the stages join up on a textured scene
ray-cast in numpy (fast) and on the simulated capture ``configs/data/capture_tiny.yaml``
(Mitsuba, slow), whose poses are recovered; a finished SfM is reused; docs/cameras.md's user
guide runs as written.
"""

from __future__ import annotations

import json
import math
import re
import shlex
import shutil
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from nesp_s2l2.capture.pipeline import CaptureError, CaptureSettings, dataset_from_raw
from nesp_s2l2.capture.sfm import SfmSettings
from nesp_s2l2.cli import capture as capture_cli
from nesp_s2l2.data import load_dataset
from nesp_s2l2.data.dofp import raw_image_to_stokes
from nesp_s2l2.eval.pose_errors import pose_errors
from nesp_s2l2.io.raw import write_raw_png
from tests.capture.capture_helpers import render_raw_folder

REPO = Path(__file__).resolve().parents[2]
GUIDE = REPO / "docs" / "cameras.md"
FAST_TRAIN = [
    "train.steps=12",
    "train.eval_every=0",
    "train.bare_mlp_every=0",
    "train.checkpoint_every=0",
    "train.threads=1",
    "train.batch_rays=256",
    "sampler.num_samples=16",
]


def _run_cli(argv: list[str], capsys) -> tuple[int, str]:
    code = capture_cli.main([*argv, "--no-progress"])
    return code, capsys.readouterr().err


def _assert_one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("nesp-capture: error: "), err
    for needle in needles:
        assert needle in lines[0], lines[0]


def _refused(tmp_path: Path, capsys, *needles: str, sensor: str = "IMX250MZR") -> None:
    """``nesp-capture --raw tmp_path/raw``: one line naming ``needles``, no output folder."""
    out = tmp_path / "out"
    argv = ["--raw", str(tmp_path / "raw"), "--sensor", sensor, "--out", str(out)]
    _assert_one_line_error(*_run_cli(argv, capsys), *needles)
    assert not out.exists()


def _raw_dir(tmp_path: Path) -> Path:
    (tmp_path / "raw").mkdir()
    return tmp_path / "raw"


def _raw(folder: Path, name: str, shape=(16, 16), seed=0) -> Path:
    values = np.random.default_rng(seed).integers(0, 4096, shape)
    return write_raw_png(folder / name, values, bits=12)


# ---------------------------------------------------------------------- bad input
def test_empty_folder(tmp_path, capsys):
    _raw_dir(tmp_path)
    _refused(tmp_path, capsys, "holds no raw frames")


def test_jpegs_are_not_raw_frames(tmp_path, capsys):
    raw = _raw_dir(tmp_path)
    for i in range(3):
        iio.imwrite(raw / f"img_{i}.jpg", np.zeros((16, 16, 3), np.uint8))
    _refused(tmp_path, capsys, "no raw frames but 3 other images", "img_0.jpg")


@pytest.mark.parametrize("channels", [3, 4])
def test_colour_pngs_are_not_raw_mosaics(tmp_path, capsys, channels):
    """8-bit RGB(A) PNGs next to a valid raw frame: refused naming the first colour file."""
    raw = _raw_dir(tmp_path)
    _raw(raw, "a_raw.png")
    iio.imwrite(raw / "b_colour.png", np.zeros((16, 16, channels), np.uint8))
    kind = "RGB" if channels == 3 else "RGBA"
    _refused(tmp_path, capsys, "b_colour.png", f"not a raw mosaic but a {kind} image")


def test_frames_of_mixed_size(tmp_path, capsys):
    raw = _raw_dir(tmp_path)
    for i in range(3):
        _raw(raw, f"f{i}.png")
    _raw(raw, "odd_one.png", shape=(16, 24))
    _refused(tmp_path, capsys, "mixed size", "3 of 16x16", "1 of 24x16 (odd_one.png)")


def test_unknown_sensor(tmp_path, capsys):
    _raw(_raw_dir(tmp_path), "f.png")
    _refused(tmp_path, capsys, "unknown DoFP sensor 'IMX999'", "IMX250MZR", sensor="IMX999")


def test_odd_mosaic_for_the_colour_sensor(tmp_path, capsys):
    _raw(_raw_dir(tmp_path), "f.png", shape=(18, 18))
    _refused(tmp_path, capsys, "multiples of 4", sensor="IMX250MYR")


def test_missing_pycolmap_says_how_to_install(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "pycolmap" else real(name, *a)
    )
    _raw(_raw_dir(tmp_path), "f.png")
    _refused(tmp_path, capsys, "pip install 'nesp_s2l2[capture]'")


def test_output_folder_of_other_content_is_refused(tmp_path, capsys):
    raw, out = _raw_dir(tmp_path), tmp_path / "out"
    out.mkdir()
    _raw(raw, "f.png")
    (out / "notes.txt").write_text("mine")
    code, err = _run_cli(["--raw", str(raw), "--sensor", "IMX250MZR", "--out", str(out)], capsys)
    _assert_one_line_error(code, err, "is not a nesp-capture dataset")
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


@pytest.mark.slow
def test_sfm_registering_too_few_frames(tmp_path, capsys):
    """Frames of pure noise: COLMAP registers none; the error counts and names them and the
    output folder is gone (SfM ran in its hidden staging folder)."""
    raw = _raw_dir(tmp_path)
    for i in range(4):
        _raw(raw, f"noise_{i}.png", shape=(64, 64), seed=i)
    _refused(tmp_path, capsys, "registered 0 of 4 frames", "noise_0.png", "noise_3.png")


# ---------------------------------------------------------------------- the stages join up
@pytest.fixture(scope="module")
def numpy_capture(tmp_path_factory):
    """24 raw frames (160², 12 bit) of the numpy-rendered textured scene, their true c2w."""
    folder = tmp_path_factory.mktemp("numpy_capture") / "raw"
    c2ws, focal = render_raw_folder(folder, count=24, size=160)
    return folder, np.stack(c2ws), focal


def _frames(out: Path) -> tuple[dict, list[dict]]:
    doc = json.loads((out / "transforms.json").read_text())
    return doc, doc["frames"]


@pytest.mark.slow
def test_numpy_capture_poses_splits_and_resume(numpy_capture, tmp_path):
    """All frames registered; poses within 1° and 1 % of the rig after alignment, focal
    within 1 %; every 8th frame held out; the EXRs are the DoFP path's Stokes of the raws;
    a second run reuses the SfM and only re-levels the world (``--up none``: COLMAP's)."""
    raw, true_c2w, focal = numpy_capture
    out = tmp_path / "out"
    # One COLMAP thread: the seeded SfM is then the same run every time (0.42°, 0.31 %); with
    # all cores its multi-threaded mapping varies from run to run (0.45°–1.29 seen).
    settings = CaptureSettings(sfm=SfmSettings(init_min_inliers=30, threads=1))
    summary = dataset_from_raw(raw, out, settings, progress=False)
    assert summary["registered"] == 24 and not summary["sfm_reused"]
    assert set(summary["timings_s"]) == {
        "scan",
        "demosaic",
        "features",
        "matching",
        "mapping",
        "write",
    }
    doc, frames = _frames(out)
    index = [int(f["raw"][5:8]) for f in frames]
    errors = pose_errors(np.array([f["transform_matrix"] for f in frames]), true_c2w[index])
    assert errors["rotation_deg_max"] < 1.0 and errors["centre_pct_max"] < 1.0
    assert abs(doc["fl_x"] / focal - 1) < 0.01 and abs(doc["fl_y"] / focal - 1) < 0.01
    assert [f["split"] == "test" for f in frames] == [i % 8 == 0 for i in index]
    stokes, mask = raw_image_to_stokes(raw / "view_005.png", "IMX250MZR", white_level=65520)
    ds = load_dataset(out)
    view = next(v for v in ds.splits["train"] if v.name == "view_005")
    np.testing.assert_array_equal(view.stokes.numpy(), stokes)
    np.testing.assert_array_equal(view.mask.numpy(), mask)
    assert not view.mask[..., 3].any()
    up = np.mean([np.asarray(f["transform_matrix"])[:3, 1] for f in frames], axis=0)
    np.testing.assert_allclose(up / np.linalg.norm(up), [0, 0, 1], atol=1e-9)
    assert not any(p.name.startswith(".") for p in out.iterdir())

    again = dataset_from_raw(raw, out, CaptureSettings(up="none", sfm=settings.sfm), progress=False)
    assert again["sfm_reused"] and "features" not in again["timings_s"]
    doc2, frames2 = _frames(out)
    assert doc2["world"]["up"] == "none" and doc2["world"]["from_sfm"] == np.eye(4).tolist()
    errors2 = pose_errors(np.array([f["transform_matrix"] for f in frames2]), true_c2w[index])
    assert errors2["rotation_deg_max"] == pytest.approx(errors["rotation_deg_max"], abs=1e-6)


def test_unknown_holdout_name_is_refused(tmp_path):
    raw = tmp_path / "raw"
    raw.mkdir()
    _raw(raw, "a.png")
    with pytest.raises(CaptureError, match="--holdout: no such frames: zz"):
        dataset_from_raw(raw, tmp_path / "out", CaptureSettings(holdout=("zz.png",)))
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------- the simulated capture
@pytest.fixture(scope="session")
def capture_tiny(tmp_path_factory):
    """The ``capture_tiny`` preset (Mitsuba) and its 14 raw frames collected into one folder
    as a camera writes them (``cam_0000.png`` …), with their true c2w in that order."""
    from data_gen.cli import main

    root = tmp_path_factory.mktemp("capture_tiny")
    data = root / "dataset"
    assert (
        main(
            [
                "--config",
                str(REPO / "configs/data/capture_tiny.yaml"),
                "--out",
                str(data),
                "--quiet",
            ]
        )
        == 0
    )
    meta = json.loads((data / "transforms.json").read_text())
    raw = root / "raw"
    raw.mkdir()
    c2ws = []
    for i, frame in enumerate(meta["frames"]):
        shutil.copyfile(data / frame["raw_file_path"], raw / f"cam_{i:04d}.png")
        c2ws.append(frame["transform_matrix"])
    return raw, np.array(c2ws), meta


@pytest.mark.mitsuba
@pytest.mark.slow
def test_capture_tiny_recovers_the_cameras(capture_tiny, tmp_path, capsys):
    raw, true_c2w, meta = capture_tiny
    out = tmp_path / "out"
    # --threads 1: the seeded SfM gives the same poses on every run (see above).
    code = capture_cli.main(
        ["--raw", str(raw), "--sensor", "IMX250MZR", "--out", str(out), "--no-progress"]
        + ["--threads", "1"]
    )
    assert code == 0, capsys.readouterr().err
    assert "14 of 14 frames registered (12 train, 2 test)" in capsys.readouterr().out
    doc, frames = _frames(out)
    index = [int(f["raw"][4:8]) for f in frames]
    errors = pose_errors(np.array([f["transform_matrix"] for f in frames]), true_c2w[index])
    assert errors["rotation_deg_max"] < 1.5 and errors["centre_pct_max"] < 1.5
    assert abs(doc["fl_x"] / meta["fl_x"] - 1) < 0.02
    box = np.array(doc["scene_bbox"])
    cams = np.array([f["transform_matrix"] for f in frames])[:, :3, 3]
    assert np.all(box[0] < 0) and np.all(box[1] > 0)  # centred on the origin
    assert np.median(np.linalg.norm(cams, axis=1)) == pytest.approx(4.0, rel=1e-6)


def _guide_commands() -> list[list[str]]:
    """The shell commands of docs/cameras.md's user guide, in order."""
    text = GUIDE.read_text()
    section = text[text.index("## From a folder of raw DoFP images to a trained field") :]
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", section, re.S):
        commands += [
            shlex.split(line) for line in block.replace("\\\n", " ").splitlines() if line.strip()
        ]
    return commands


@pytest.mark.mitsuba
@pytest.mark.slow
def test_user_guide_commands(capture_tiny, tmp_path, monkeypatch):
    """Every command of the guide, as written, with the guide's folders under a temporary
    folder, the raw folder replaced by the simulated capture's, nesp-train shortened and the
    orbit cut to 4 views."""
    from nesp_s2l2.cli import render as render_cli
    from nesp_s2l2.cli import train as train_cli

    raw, _, _ = capture_tiny
    commands = _guide_commands()
    assert [c[0] for c in commands] == ["nesp-capture", "nesp-train", "nesp-render", "nesp-render"]
    (tmp_path / "configs").symlink_to(REPO / "configs")
    (tmp_path / "captures" / "mycam").mkdir(parents=True)
    shutil.copytree(raw, tmp_path / "captures" / "mycam" / "raw")
    monkeypatch.chdir(tmp_path)
    mains = {
        "nesp-capture": capture_cli.main,
        "nesp-train": train_cli.main,
        "nesp-render": render_cli.main,
    }
    for program, *args in commands:
        if program == "nesp-train":
            args += ["--no-progress", *FAST_TRAIN]
        if program == "nesp-capture":
            args += ["--no-progress"]
        if "--orbit" in args:  # 4 orbit views instead of 36
            args[args.index("--orbit") + 1] = "4"
        assert mains[program](args) == 0, f"{program} {' '.join(args)}"
    metrics = json.loads((tmp_path / "runs/mycam/metrics.json").read_text())
    assert metrics["s3_observed"] is False and metrics["eval_views"] == 2
    assert math.isfinite(metrics["s0_psnr"])
    rendered = json.loads((tmp_path / "runs/mycam/render_test/metrics.json").read_text())
    assert rendered["s1_rmse"] == metrics["s1_rmse"]
    assert (tmp_path / "runs/mycam/render_test/cam_0000_panel.png").is_file()
    assert (tmp_path / "runs/mycam/orbit/orbit.gif").is_file()
