"""A run folder is self-contained and survives a damaged checkpoint.

- nesp-train saves data.root absolute: nesp-render --run and nesp-train --resume work from
  another working directory than the one the run was trained in (a relative data.root would
  point nowhere there);
- every save keeps the checkpoint before it (checkpoints/previous.pt); a truncated last.pt
  falls back to it with a warning (nesp-render, nesp-train --resume), and when nothing is
  readable the CLIs print one line naming the file, no traceback.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
import torch
import yaml

from nesp_s2l2.cli import render as render_cli
from nesp_s2l2.cli import train as train_cli
from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.io.exr import write_stokes_exr
from nesp_s2l2.train.checkpoints import (
    CheckpointError,
    checkpoint_path,
    load_checkpoint,
    previous_checkpoint_path,
    save_checkpoint,
)
from nesp_s2l2.train.config import config_from_dict, load_config
from nesp_s2l2.train.runs import run_is_finished, same_experiment, train_or_reuse

pytestmark = pytest.mark.slow  # a 5-step training run and five CLI calls: about a minute

MODEL = {
    "head": "s2l2",
    "pos_frequencies": 2,
    "dir_frequencies": 1,
    "width": 8,
    "depth": 1,
    "skip": None,
    "view_width": 8,
    "background_width": 8,
    "background_depth": 1,
    "background_frequencies": 1,
}
TRAIN = {
    "steps": 5,
    "batch_rays": 32,
    "seed": 3,
    "device": "cpu",
    "threads": 1,
    "eval_every": 0,
    "checkpoint_every": 2,  # saves after steps 2, 4 and the final one after step 5
    "log_every": 1,
    "bare_mlp_every": 0,
}


def _write_dataset(root: Path) -> None:
    """The analytic scene as a nesp dataset folder (transforms.json + Stokes EXRs)."""
    ds = analytic_scene(size=8, train_azimuths=4, test_azimuths=(22.0,))
    frames = []
    for split, views in ds.splits.items():
        (root / split).mkdir(parents=True)
        for view in views:
            write_stokes_exr(root / split / f"{view.name}.exr", view.stokes.numpy())
            frames.append(
                {
                    "file_path": f"{split}/{view.name}.exr",
                    "split": split,
                    "transform_matrix": view.c2w.tolist(),
                }
            )
    first = ds.splits["train"][0]
    doc = {
        "camera_angle_x": first.fov_x,
        "w": first.width,
        "h": first.height,
        "stokes_frame": "mitsuba_camera",
        "channels": ds.channels,
        "scene_bbox": torch.as_tensor(ds.scene_bbox).tolist(),
        "frames": frames,
    }
    (root / "transforms.json").write_text(json.dumps(doc))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A 5-step run trained in ``made/`` with the relative ``data.root: data``."""
    base = tmp_path_factory.mktemp("runfolder")
    made = base / "made"
    _write_dataset(made / "data")
    config = {"name": "runfolder", "data": {"root": "data"}, "model": MODEL, "train": TRAIN}
    (made / "exp.yaml").write_text(yaml.safe_dump(config))
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(made)
        assert train_cli.main(["--config", "exp.yaml", "--out", "run", "--no-progress"]) == 0
    (base / "elsewhere").mkdir()
    return made / "run"


def _copy(run: Path, tmp_path: Path) -> Path:
    shutil.copytree(run, tmp_path / "run")
    return tmp_path / "run"


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def test_config_holds_absolute_data_paths_and_is_recognised(trained, monkeypatch):
    saved = load_config(trained / "config.yaml")
    assert saved.data.root == str(trained.parent / "data")
    monkeypatch.chdir(trained.parent)  # a re-run of the relative config from where it ran
    relative = config_from_dict(yaml.safe_load((trained.parent / "exp.yaml").read_text()))
    assert same_experiment(relative, saved) and run_is_finished(relative, trained)
    monkeypatch.chdir(trained.parent.parent / "elsewhere")  # "data" now means another folder
    assert not same_experiment(relative, saved) and not run_is_finished(relative, trained)


def test_each_save_keeps_the_previous_checkpoint(trained, tmp_path):
    assert load_checkpoint(checkpoint_path(trained))["step"] == 5
    assert load_checkpoint(previous_checkpoint_path(trained))["step"] == 4
    path = tmp_path / "checkpoints" / "last.pt"
    save_checkpoint(path, {"model": {}, "step": 1})
    save_checkpoint(path, {"model": {}, "step": 2})
    assert load_checkpoint(path)["step"] == 2
    assert load_checkpoint(tmp_path / "checkpoints" / "previous.pt")["step"] == 1
    assert sorted(p.name for p in path.parent.iterdir()) == ["last.pt", "previous.pt"]


def test_render_from_elsewhere_and_with_a_truncated_checkpoint(trained, tmp_path, capsys):
    run = _copy(trained, tmp_path)
    (tmp_path / "cwd").mkdir()
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(tmp_path / "cwd")
        args = ["--run", str(run), "--split", "test", "--out", str(tmp_path / "r")]
        assert render_cli.main(args) == 0
        assert math.isfinite(json.loads((tmp_path / "r" / "metrics.json").read_text())["s0_psnr"])
        capsys.readouterr()
        _truncate(checkpoint_path(run))
        assert render_cli.main([*args[:-1], str(tmp_path / "r2")]) == 0
        err = capsys.readouterr().err
        assert f"checkpoint {checkpoint_path(run)} is damaged" in err
        assert f"using the one before it, {previous_checkpoint_path(run)} (step 4)" in err
        _truncate(previous_checkpoint_path(run))
        assert render_cli.main([*args[:-1], str(tmp_path / "r3")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert err.startswith(f"nesp-render: error: checkpoint {checkpoint_path(run)} is damaged")


def test_resume_from_elsewhere_falls_back_and_loses_nothing(trained, tmp_path, capsys):
    run = _copy(trained, tmp_path)
    _truncate(checkpoint_path(run))
    (tmp_path / "cwd").mkdir()
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(tmp_path / "cwd")
        args = ["--out", str(run), "--resume", "--no-progress", "train.steps=7"]
        assert train_cli.main(args) == 0
    assert "using the one before it" in capsys.readouterr().err
    # resumed at step 4; the save after step 6 did not rotate the damaged file in
    assert load_checkpoint(checkpoint_path(run))["step"] == 7
    assert load_checkpoint(previous_checkpoint_path(run))["step"] == 6
    assert json.loads((run / "metrics.json").read_text())["steps"] == 7


def test_resume_with_no_readable_checkpoint_is_one_line(trained, tmp_path, capsys):
    run = _copy(trained, tmp_path)
    _truncate(checkpoint_path(run))
    previous_checkpoint_path(run).unlink()
    assert train_cli.main(["--out", str(run), "--resume", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert err.startswith(f"nesp-train: error: checkpoint {checkpoint_path(run)} is damaged")
    with pytest.raises(CheckpointError, match="is not a nesp-train checkpoint"):
        torch.save([1, 2], tmp_path / "other.pt")
        load_checkpoint(tmp_path / "other.pt")


def test_reuse_of_a_finished_run_trains_nothing(trained, tmp_path):
    run = _copy(trained, tmp_path)
    config = load_config(run / "config.yaml")
    stamp = checkpoint_path(run).stat().st_mtime_ns
    result = train_or_reuse(config, run)
    assert result.reused and result.metrics["steps"] == 5
    assert checkpoint_path(run).stat().st_mtime_ns == stamp
