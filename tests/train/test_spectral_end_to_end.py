"""Spectral fields end to end on the 3-band preset (configs/experiments/spectral_tiny.yaml):
nesp-train, on the session's spectral_tiny dataset (tests/conftest.py), trains a
wavelength-conditioned S2L2 field on 500 and 600 nm only, and is scored at 500, 550 and
600 nm; nesp-render renders any in-range wavelength and refuses others without --extrapolate.

Physics checked on the learned sky (the polarizing dome under an emitter whose spectrum falls
with the wavelength; ground truth s0 = 0.95, 0.80, 0.65 at 500, 550, 600 nm): the field's sky
falls with the wavelength too, and at 550 nm — never trained — it lies between its 500 and
600 nm values. A field that ignored the wavelength would give one value at all three.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest
import torch

from nesp_s2l2.cli import render as render_cli
from nesp_s2l2.cli import train as train_cli
from nesp_s2l2.data import PolarDataset, load_dataset
from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.eval.views import render_view
from nesp_s2l2.io.exr import read_exr_channels
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.runs import load_run
from nesp_s2l2.train.trainer import Trainer

REPO = Path(__file__).resolve().parents[2]
CONFIG = "configs/experiments/spectral_tiny.yaml"

pytestmark = pytest.mark.mitsuba


@pytest.fixture(scope="module")
def spectral_run(tmp_path_factory, spectral_tiny):
    """(run folder, data folder): 80 steps on bands 500 and 600 nm, scored at 500-600."""
    run, data = tmp_path_factory.mktemp("spectral") / "run", spectral_tiny
    cwd = Path.cwd()
    try:
        os.chdir(REPO)  # data.generate is relative to the repository
        rc = train_cli.main(
            [
                "--config",
                CONFIG,
                "--out",
                str(run),
                "--no-progress",
                f"data.root={data}",
                "data.bands_nm=[500, 600]",
                "eval.bands_nm=[500, 550, 600]",
                "train.steps=80",
                "train.threads=1",
                "train.eval_every=40",
            ]
        )
    finally:
        os.chdir(cwd)
    assert rc == 0
    return run, data


@pytest.mark.slow
def test_spectral_run_metrics_and_checkpoint(spectral_run):
    run, data = spectral_run
    assert load_dataset(data).wavelengths_nm == [500.0, 550.0, 600.0]
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["spectral"] is True
    assert metrics["train_wavelengths_nm"] == [500.0, 600.0]
    assert metrics["eval_wavelengths_nm"] == [500.0, 550.0, 600.0]
    assert sorted(metrics["per_channel"]) == ["500", "550", "600"]
    for band in metrics["per_channel"].values():
        for key in ("s0_psnr", "stokes_psnr", "jump_score", "jump_excess"):
            assert band[key] is not None and math.isfinite(band[key]), key
    assert metrics["final_loss"] < metrics["first_loss"]
    log = [json.loads(x) for x in (run / "train_log.jsonl").read_text().splitlines()]
    assert [r["eval"]["step"] for r in log if "eval" in r] == [40, 80]

    config, model, dataset = load_run(run, "cpu")  # checkpoint round trip
    assert model.spectral and model.head.num_outputs == 12  # S2L2 stays 12 numbers
    assert model.trained_wavelengths_nm.tolist() == [500.0, 600.0]
    view = dataset.splits["test"][0]
    sky = render_view(model, view, wavelengths_nm=[500.0, 550.0, 600.0])["stokes"][0, :, :, 0]
    gt = view.stokes[0, :, :, 0]
    assert float(gt[:, 0].mean()) > float(gt[:, 1].mean()) > float(gt[:, 2].mean())
    s0 = sky.mean(0)  # (3,): the top row is sky
    assert float(s0[0]) > float(s0[1]) > float(s0[2]), s0  # in between at the untrained 550
    assert float(s0[2] / s0[0]) < 0.9, s0  # ground truth 0.69; a wavelength-blind field: 1


def _render(run: Path, out: Path, *args: str) -> int:
    """``nesp-render --run <run> --split test --out <out> <args>``: its exit status."""
    return render_cli.main(["--run", str(run), "--split", "test", "--out", str(out), *args])


@pytest.mark.slow
def test_nesp_render_any_wavelength_in_range_and_refuses_others(spectral_run, tmp_path, capsys):
    run, _ = spectral_run
    out = tmp_path / "r525"
    assert _render(run, out, "--wavelengths", "525,575.5", "--s2l2-channels") == 0
    assert not (out / "metrics.json").exists()  # no ground truth at 525 nm
    channels = read_exr_channels(out / "test_000.exr")
    for name in ("S0.525", "S3.575.5", "S2L2_00.525", "S2L2_11.575.5"):
        assert name in channels and bool(torch.isfinite(torch.as_tensor(channels[name])).all())
    capsys.readouterr()
    assert _render(run, tmp_path / "x", "--wavelengths", "650") == 2
    err = capsys.readouterr().err
    assert "650 nm is outside the trained range [500, 600] nm" in err and "--extrapolate" in err
    assert _render(run, tmp_path / "x", "--wavelengths", "0.55") == 2
    assert "micrometres" in capsys.readouterr().err
    out = tmp_path / "r650"
    assert _render(run, out, "--wavelengths", "650", "--extrapolate") == 0
    assert "S0.650" in read_exr_channels(out / "test_000.exr")
    out = tmp_path / "default"  # default: eval.bands_nm, all in the dataset: scored
    assert _render(run, out) == 0
    rendered = json.loads((out / "metrics.json").read_text())
    assert rendered["wavelengths_nm"] == [500.0, 550.0, 600.0]
    assert sorted(rendered["per_channel"]) == ["500", "550", "600"]


@pytest.mark.slow
def test_band_as_channel_on_the_same_data(spectral_run, tmp_path, capsys):
    _, data = spectral_run
    run = tmp_path / "bac"
    rc = train_cli.main(
        [
            "--config",
            str(REPO / CONFIG),
            "--out",
            str(run),
            "--no-progress",
            f"data.root={data}",
            "model.spectral=false",
            "train.steps=20",
            "train.threads=1",
            "train.eval_every=0",
        ]
    )
    assert rc == 0
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["spectral"] is False and sorted(metrics["per_channel"]) == ["500", "550", "600"]
    _, model, _ = load_run(run, "cpu")
    assert not model.spectral and model.head.num_outputs == 3 * 12  # one channel per band
    capsys.readouterr()
    assert _render(run, tmp_path / "x", "--wavelengths", "550") == 2
    assert "no wavelength input" in capsys.readouterr().err


def test_spectral_training_needs_spectral_data_and_known_bands(tmp_path):
    config = load_config(REPO / CONFIG, ["train.steps=1"])
    with pytest.raises(ValueError, match="model.spectral: needs a spectral dataset"):
        Trainer(config, tmp_path / "a", dataset=analytic_scene(size=4, train_azimuths=2))
    rgb = analytic_scene(size=4, train_azimuths=2)  # its 3 channels renamed as bands
    spectral = PolarDataset(
        rgb.root, ["500", "550", "600"], rgb.splits, rgb.scene_bbox, {}, [500.0, 550.0, 600.0]
    )
    config = load_config(REPO / CONFIG, ["train.steps=1", "data.bands_nm=[500, 510]"])
    with pytest.raises(ValueError, match=r"data.bands_nm\[1\] = 510 nm is not a band"):
        Trainer(config, tmp_path / "b", dataset=spectral)
