"""The noise ceiling of a polarizer-angle capture (:mod:`nesp_s2l2.experiments.real_capture`)
on captures written here: exact Malus images, the same with known independent noise, and a
breach of Malus's law in one image."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from nesp_s2l2.experiments.real_capture import ANGLES, malus_noise_ceiling


def _write(root, view, images):
    for angle, image in zip(ANGLES, images, strict=True):
        folder = root / f"I-{angle:02d}"
        folder.mkdir(parents=True, exist_ok=True)
        np.save(folder / f"{view}.npy", image.astype(np.float32))


def _malus(shape, seed):
    rng = np.random.default_rng(seed)
    s0 = rng.uniform(0.2, 1.0, shape)
    dolp, aolp = rng.uniform(0, 0.5, shape), rng.uniform(0, math.pi, shape)
    s1, s2 = s0 * dolp * np.cos(2 * aolp), s0 * dolp * np.sin(2 * aolp)
    return [
        0.5 * (s0 + s1 * math.cos(2 * math.radians(a)) + s2 * math.sin(2 * math.radians(a)))
        for a in ANGLES
    ]


def test_exact_malus_images_have_no_residual(tmp_path):
    _write(tmp_path, "000", _malus((16, 16, 3), 0))
    out = malus_noise_ceiling(tmp_path, ["000"], "linear")
    assert out["residual_rms"] < 1e-7 and out["s0_psnr_ceiling"] > 120


def test_independent_noise_is_recovered_as_the_s0_noise(tmp_path):
    sigma = 0.01
    rng = np.random.default_rng(1)
    for view in ("000", "001"):
        images = [im + rng.normal(0, sigma, im.shape) for im in _malus((120, 120, 3), 2)]
        _write(tmp_path, view, images)
    out = malus_noise_ceiling(tmp_path, ["000", "001"], "linear")
    # s0 = ΣI / 2 has noise σ: its RMSE against the truth is what the ceiling claims
    assert out["s0_noise_rmse"] == pytest.approx(sigma, rel=0.02)
    assert out["s0_psnr_ceiling"] == pytest.approx(-20 * math.log10(sigma), abs=0.2)


def test_a_breach_of_malus_law_in_one_image_is_a_quarter_residual(tmp_path):
    images = _malus((8, 8, 1), 3)
    images[1] = images[1] + 0.04  # the 45° image 0.04 too bright
    _write(tmp_path, "000", images)
    out = malus_noise_ceiling(tmp_path, ["000"], "linear")
    assert out["residual_rms"] == pytest.approx(0.01, rel=1e-5)


def test_a_missing_image_is_named(tmp_path):
    _write(tmp_path, "000", _malus((4, 4, 1), 4))
    (tmp_path / "I-90" / "000.npy").unlink()
    with pytest.raises(FileNotFoundError, match="I-90"):
        malus_noise_ceiling(tmp_path, ["000"], "linear")


@pytest.mark.slow  # a 6-step run on an angles folder and 3 snapshot renders
def test_capture_curves_score_snapshots_on_the_chosen_views_and_draw_the_chart(tmp_path):
    """An analytic scene written as a polarizer-angle capture with object masks, trained by
    the Trainer with time snapshots: the curve is scored on one held-out view, the table on
    all, each equal to rendering that snapshot's model directly; the chart and the table are
    written."""
    import imageio.v3 as iio
    import torch

    from nesp_s2l2.data.formats import export_dataset
    from nesp_s2l2.data.synthetic import analytic_scene
    from nesp_s2l2.eval.views import evaluate_views
    from nesp_s2l2.experiments.real_capture import (
        TABLE_KEYS,
        capture_chart,
        capture_curves,
        capture_table,
    )
    from nesp_s2l2.train.checkpoints import load_checkpoint
    from nesp_s2l2.train.config import config_from_dict
    from nesp_s2l2.train.runs import load_run
    from nesp_s2l2.train.snapshots import snapshot_paths
    from nesp_s2l2.train.trainer import Trainer
    from tests.train.train_helpers import TINY_MODEL, HalfSecondClock

    capture = tmp_path / "capture"
    capture.mkdir()
    export_dataset(
        analytic_scene(size=8, train_azimuths=4, test_azimuths=(22.0, 113.0)), "angles", capture
    )
    names = sorted(p.stem for p in (capture / "I-00").iterdir())
    (capture / "masks").mkdir()
    for name in names:  # the object: the image's middle
        mask = np.zeros((8, 8), np.uint8)
        mask[2:6, 2:6] = 255
        iio.imwrite(capture / "masks" / f"{name}.png", mask)
    train = {
        "steps": 6,
        "max_seconds": None,
        "batch_rays": 64,
        "seed": 1,
        "threads": 1,
        "checkpoint_every": 0,
        "log_every": 1,
        "bare_mlp_every": 0,
        "snapshot_seconds": [1.0, 2.0, 3.0],
    }
    config = config_from_dict(
        {
            "name": "capture",
            "model": TINY_MODEL,
            "train": train,
            "data": {
                "root": str(capture),
                "format": "angles",
                "generate": None,
                "format_options": {"response": "linear"},
            },
        }
    )
    run = tmp_path / "run"
    trainer = Trainer(config, run, progress=False)
    trainer.clock = HalfSecondClock().perf_counter
    trainer.train()
    _, trained, dataset = load_run(run)
    test = dataset.splits["test"]
    assert len(test) >= 2 and all(v.object_mask is not None for v in test)
    scored = capture_curves({"s2l2": run}, curve_views=[test[1].name], table_seconds=[2.0])
    curve, table = scored["s2l2"]["curve"], scored["s2l2"]["table"]
    # the table: the 2 s snapshot on every view, then the run's final metrics.json
    assert [p["step"] for p in curve] == [2, 4, 6] and [p["step"] for p in table] == [4, 6]
    final = json.loads((run / "metrics.json").read_text())
    assert table[1]["s0_psnr"] == final["s0_psnr"] and table[1]["elapsed"] == 3.0
    paths = snapshot_paths(run)
    for views, point, path in ((test[1:], curve[0], paths[0]), (test, table[0], paths[1])):
        trained.load_state_dict(load_checkpoint(path)["model"])
        with torch.no_grad():
            direct = evaluate_views(trained, views, progress=False)
        for key in ("s0_psnr", "s0_psnr_object", "stokes_psnr"):
            assert point[key] == pytest.approx(direct[key], abs=1e-9)
    png = capture_chart(scored, tmp_path / "chart.png", curve_views=1, ceiling=30.0)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = capture_table(scored).splitlines()
    assert len(lines) == 4 and lines[2].startswith("| s2l2 | 0.0 | 4 | ")
    assert lines[3].startswith("| s2l2 | 0.1 | 6 | ")
    assert len(lines[2].split("|")) == len(TABLE_KEYS) + 5
    assert f"{table[0]['s0_psnr']:.2f}" in lines[2]


def test_trivial_baselines_against_hand_computed_errors():
    """Two training views of constant s0 a and b, one test view at the first camera seeing a
    (and, where unobserved, garbage): the nearest view is exact, the mean image and the
    constant both miss by (a − b)/2 everywhere observed."""
    import dataclasses

    import torch

    from nesp_s2l2.data.synthetic import analytic_scene
    from nesp_s2l2.experiments.real_capture import trivial_baselines

    data = analytic_scene(size=6, train_azimuths=2, test_azimuths=(0.0,))
    first, second = data.splits["train"][:2]
    a, b = 0.8, 0.2

    def filled(view, value, mask=None):
        stokes = torch.zeros_like(view.stokes)
        stokes[..., 0] = value
        return dataclasses.replace(view, stokes=stokes, mask=mask)

    mask = torch.ones_like(first.stokes, dtype=torch.bool)
    mask[0, :, :, :] = False  # the top row unobserved
    test = filled(dataclasses.replace(data.splits["test"][0], c2w=first.c2w.clone()), a, mask)
    test.stokes[0, :, :, 0] = 99.0  # never counted
    splits = {"train": [filled(first, a), filled(second, b)], "test": [test]}
    out = trivial_baselines(dataclasses.replace(data, splits=splits))
    assert out["nearest_view"] == math.inf
    want = -10 * math.log10(((a - b) / 2) ** 2)
    assert out["mean_image"] == pytest.approx(want, abs=1e-5)  # a, b in float32
    assert out["constant"] == pytest.approx(want, abs=1e-5)


def test_resolution_ceiling_of_a_flat_image_and_a_pixel_checkerboard(tmp_path):
    """A constant s0 survives any box filter (inf dB); a checkerboard of 1-pixel squares
    m ± a averages to m over every even block, so the error is a everywhere: −10 log10 a²."""
    from nesp_s2l2.experiments.real_capture import resolution_ceiling

    flat = np.full((8, 8, 3), 0.3)
    board = 0.4 + 0.1 * np.where(np.indices((8, 8)).sum(0) % 2 == 0, 1.0, -1.0)[..., None]
    for view, s0 in (("000", flat), ("001", np.repeat(board, 3, axis=2))):
        _write(tmp_path, view, [s0 / 2.0] * 4)  # unpolarized: I = s0 / 2 behind each polarizer
    out = resolution_ceiling(tmp_path, ["000", "001"], (2, 4), "linear")
    assert set(out) == {2, 4}
    for d in (2, 4):
        assert out[d]["000"] == math.inf
        assert out[d]["001"] == pytest.approx(-10 * math.log10(0.1**2), abs=1e-4)
