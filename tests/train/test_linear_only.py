"""Linear-only supervision: a division-of-focal-plane camera observes s0, s1, s2
but never s3, and a saturated pixel observes nothing.

- the loss and the metrics see only observed entries: corrupting unobserved targets (NaN,
  or any value) changes neither; the loss equals an independent masked mean;
- metrics report an unobserved component as not observed (null + ``s3_observed: false``, "not
  observed" in the tables), never as a number;
- the one-config path (``configs/experiments/tiny_dofp.yaml``: raw mosaics for training,
  clean Stokes EXRs for scoring) trains, and a corrupted s3 target leaves training bit for bit
  unchanged; renders of models trained that way stay physical (DoP ≤ 1);
- the user-guide path of docs/cameras.md: a folder of raw mosaics + a nerfstudio-style
  transforms.json → ``nesp-train`` → ``nesp-render``.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from nesp_s2l2.data import load_dataset
from nesp_s2l2.data.config import DataConfig
from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.eval.metrics import MetricAccumulator
from nesp_s2l2.eval.report import metrics_table, summary_line
from nesp_s2l2.eval.views import render_view
from nesp_s2l2.model import stokes_loss
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.trainer import Trainer

REPO = Path(__file__).resolve().parents[2]
TINY_DOFP = "configs/experiments/tiny_dofp.yaml"
FAST = [
    "train.steps=12",
    "train.eval_every=0",
    "train.bare_mlp_every=0",
    "train.checkpoint_every=0",
    "train.threads=1",
]


def _linear_only_mask(shape: tuple[int, ...], generator: torch.Generator) -> torch.Tensor:
    """s3 never observed; about a quarter of the pixels saturated (nothing observed)."""
    mask = torch.ones(shape, dtype=torch.bool)
    mask[..., 3] = False
    saturated = torch.rand(shape[:-2], generator=generator) < 0.25
    mask[saturated] = False
    return mask


def _corrupt(target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Unobserved entries replaced by NaN (s0..s2 of saturated pixels) and 7 (s3)."""
    bad = target.clone()
    bad[~mask] = float("nan")
    bad[..., 3] = torch.where(mask[..., 3], bad[..., 3], 7.0)
    return bad


# ------------------------------------------------------------------------------ the loss
def test_masked_loss_is_the_mean_over_observed_entries_only():
    g = torch.Generator().manual_seed(0)
    pred = torch.randn(64, 3, 4, generator=g, dtype=torch.float64, requires_grad=True)
    target = torch.randn(64, 3, 4, generator=g, dtype=torch.float64)
    mask = _linear_only_mask((64, 3, 4), g)
    weights = torch.tensor([1.0, 2.0, 3.0, 4.0], dtype=torch.float64)

    loss = stokes_loss(pred, target, weights, mask)
    (grad,) = torch.autograd.grad(loss, pred)
    p, t, m = pred.detach().numpy(), target.numpy(), mask.numpy()
    oracle = (((p - t) ** 2 * weights.numpy())[m]).sum() / m.sum()
    assert float(loss.detach()) == pytest.approx(oracle, rel=1e-12)

    bad_loss = stokes_loss(pred, _corrupt(target, mask), weights, mask)
    (bad_grad,) = torch.autograd.grad(bad_loss, pred)
    assert float(bad_loss.detach()) == float(loss.detach())
    assert torch.equal(bad_grad, grad) and bool(torch.isfinite(bad_grad).all())
    assert bool((grad[~mask] == 0).all())
    # all observed = no mask
    full = torch.ones_like(mask)
    assert float(stokes_loss(pred, target, weights, full).detach()) == pytest.approx(
        float(stokes_loss(pred, target, weights).detach()), rel=1e-12
    )
    with pytest.raises(ValueError, match="mask: expected a bool tensor shaped like pred"):
        stokes_loss(pred, target, weights, mask[:10])


# ------------------------------------------------------------------------------ metrics
def _band_view(h: int = 6, w: int = 8, c: int = 1, seed: int = 1):
    """Prediction, target, directions, mask of a view whose rows all lie within ±1.25° of
    the world xy-plane (all inside the 2° Duff band; rows 2|3 straddle the plane)."""
    g = torch.Generator().manual_seed(seed)
    elev = torch.deg2rad((torch.arange(h, dtype=torch.float64) - 2.5) * 0.5)
    azim = torch.deg2rad(torch.linspace(20.0, 60.0, w, dtype=torch.float64))
    e, a = torch.meshgrid(elev, azim, indexing="ij")
    directions = torch.stack((e.cos() * a.cos(), e.cos() * a.sin(), e.sin()), -1)
    target = torch.randn(h, w, c, 4, generator=g, dtype=torch.float64)
    pred = target + 0.1 * torch.randn(h, w, c, 4, generator=g, dtype=torch.float64)
    return pred, target, directions, _linear_only_mask((h, w, c, 4), g)


def _result(pred, target, directions, mask) -> dict:
    acc = MetricAccumulator(band_degrees=2.0)
    acc.add(pred, target, directions, mask)
    return acc.result()


def test_metrics_ignore_unobserved_entries_and_match_an_oracle():
    pred, target, directions, mask = _band_view()
    m = _result(pred, target, directions, mask)
    assert m == _result(pred, _corrupt(target, mask), directions, mask)

    p, t, k = pred.numpy(), target.numpy(), mask.numpy()
    err2 = (p - t) ** 2
    for comp in (1, 2):
        oracle = math.sqrt(err2[..., comp][k[..., comp]].mean())
        assert m[f"s{comp}_rmse"] == pytest.approx(oracle, rel=1e-12)
        assert m[f"s{comp}_psnr"] == pytest.approx(-20 * math.log10(oracle), rel=1e-12)
    assert m["s0_psnr"] == pytest.approx(-10 * math.log10(err2[..., 0][k[..., 0]].mean()))
    assert m["stokes_psnr"] == pytest.approx(-10 * math.log10(err2[k].mean()), rel=1e-12)
    lin = k[..., 1] & k[..., 2]
    band = math.sqrt(((err2[..., 1] + err2[..., 2]) / 2)[lin].mean())
    assert m["band_rmse"] == pytest.approx(band, rel=1e-12)
    assert m["outside_rmse"] is None  # every pixel is in the band
    assert m["jump_score"] is not None and math.isfinite(m["jump_score"])


def test_unobserved_s3_is_reported_as_not_observed():
    pred, target, directions, mask = _band_view()
    m = _result(pred, target, directions, mask)
    assert m["s3_rmse"] is None and m["s3_observed"] is False
    assert all(m[f"s{k}_observed"] is True for k in range(3))
    assert json.loads(json.dumps(m))["s3_rmse"] is None  # null in metrics.json
    table = metrics_table({"dofp": m}).splitlines()
    s3_row = next(row for row in table if row.startswith("s3 RMSE"))
    s1_row = next(row for row in table if row.startswith("s1 RMSE"))
    assert s3_row.endswith("not observed") and s1_row.split()[-1] == f"{m['s1_rmse']:.4f}"
    assert "| s3 RMSE | not observed |" in metrics_table({"dofp": m}, markdown=True)
    assert "s3_rmse=not observed" in summary_line(m)
    # a value missing for another reason stays a dash
    assert (
        next(r for r in metrics_table({"x": {"s3_rmse": None}}).splitlines() if "s3" in r)[-1]
        == "–"
    )
    # observed everywhere: numbers, as before masks existed
    full = _result(pred, target, directions, None)
    assert full == _result(pred, target, directions, torch.ones_like(mask))
    assert full["s3_observed"] is True and full["s3_rmse"] > 0


# ------------------------------------------------------------------------------ configs
def test_dofp_data_keys_are_validated(tmp_path):
    with pytest.raises(
        ValueError, match=r"data\.image_key: expected one of 'file_path' or .*got 'raw'"
    ):
        load_config(REPO / TINY_DOFP, ["data.image_key=raw"])
    with pytest.raises(
        ValueError, match=r"data\.sensor: expected one of 'IMX250MZR' or .*got 'IMX999'"
    ):
        load_config(REPO / TINY_DOFP, ["data.sensor=IMX999"])
    eye = np.eye(4).tolist()
    (tmp_path / "transforms.json").write_text(
        json.dumps({"camera_angle_x": 0.7, "frames": [{"file_path": "a", "transform_matrix": eye}]})
    )
    with pytest.raises(ValueError, match=r"lacks 'raw_file_path' .*capture\.kind: dofp"):
        load_dataset(tmp_path, image_key="raw_file_path")


# ------------------------------------------------------------------------------ training
@pytest.fixture(scope="module")
def tiny_dofp(tmp_path_factory) -> Path:
    """The tiny DoFP dataset, generated through the experiment config's data.generate."""
    pytest.importorskip("mitsuba")
    pytest.importorskip("polanalyser", reason="needs the [dofp] extra (OpenCV)")
    root = tmp_path_factory.mktemp("tiny_dofp") / "data"
    config = load_config(REPO / TINY_DOFP, [f"data.root={root}"])
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(REPO)  # data.generate is relative to the repository
        prepare_dataset(config.data)
    return root


def _config(root: Path, *extra: str):
    return load_config(REPO / TINY_DOFP, [f"data.root={root}", *FAST, *extra])


@pytest.mark.slow
@pytest.mark.mitsuba
def test_training_split_is_raw_and_evaluation_is_the_clean_mono_stokes(tiny_dofp):
    def training_set(**keys):
        return prepare_dataset(DataConfig(root=str(tiny_dofp), **keys))

    ds = training_set(image_key="raw_file_path", eval_image_key="file_path")
    clean = training_set()
    assert ds.channels == ["mono"] and clean.channels == ["R", "G", "B"]
    for view in ds.splits["train"]:
        assert view.stokes.shape == (24, 24, 1, 4) and not view.mask[..., 3].any()
        assert bool(view.mask[..., :3].any())
    for view, ref in zip(ds.splits["test"], clean.splits["test"], strict=True):
        np.testing.assert_allclose(view.stokes, ref.stokes.mean(2, keepdim=True), atol=1e-6)
        assert not view.mask[..., 3].any() and view.mask[..., :3].all()  # s3: not trained on
    raw_eval = training_set(image_key="raw_file_path")
    assert not torch.equal(raw_eval.splits["test"][0].stokes, ds.splits["test"][0].stokes)


@pytest.fixture(scope="module")
def trained(tiny_dofp, tmp_path_factory) -> Trainer:
    trainer = Trainer(_config(tiny_dofp), tmp_path_factory.mktemp("run") / "clean", progress=False)
    trainer.train()
    return trainer


@pytest.mark.mitsuba
@pytest.mark.slow
def test_corrupted_unobserved_targets_do_not_change_training(trained, tiny_dofp, tmp_path):
    metrics = json.loads((trained.run_dir / "metrics.json").read_text())
    assert metrics["s3_rmse"] is None and metrics["s3_observed"] is False
    assert math.isfinite(metrics["s0_psnr"]) and math.isfinite(metrics["s1_rmse"])
    assert metrics["final_loss"] < metrics["first_loss"]

    dataset = copy.deepcopy(prepare_dataset(trained.config.data))
    views = dataset.splits["train"]
    masked = sum(int((~v.mask[..., :3]).any(-1).sum()) for v in views)
    assert masked > 0  # the preset saturates a few pixels: their targets get corrupted too
    dataset.splits["train"] = [
        dataclasses.replace(v, stokes=_corrupt(v.stokes, v.mask)) for v in views
    ]
    other = Trainer(trained.config, tmp_path / "corrupted", dataset=dataset, progress=False)
    other_metrics = other.train()
    assert other.losses == trained.losses
    for key, value in trained.model.state_dict().items():
        assert torch.equal(other.model.state_dict()[key], value), key
    assert other_metrics["s1_rmse"] == metrics["s1_rmse"]


@pytest.mark.mitsuba
@pytest.mark.slow
def test_linear_only_training_renders_physical_stokes(trained, tiny_dofp, tmp_path):
    """Both kinds of head keep s0 ≥ |(s1, s2, s3)| with s3 unsupervised: the S2L2 head by its
    bounded polarized part, the Duff head by DoP = sigmoid (fields/heads.py)."""
    duff = Trainer(_config(tiny_dofp, "model.head=duff"), tmp_path / "duff", progress=False)
    duff.train()
    for trainer in (trained, duff):
        views = trainer.dataset.splits["test"] + trainer.dataset.splits["train"][:2]
        for view in views:
            s = render_view(trainer.model, view, 4096)["stokes"].double()
            assert s.shape[-2:] == (1, 4)
            polarized = torch.linalg.vector_norm(s[..., 1:], dim=-1)
            assert bool((s[..., 0] >= 0).all())
            assert bool((polarized <= s[..., 0] * (1 + 1e-5) + 1e-7).all()), trainer.model.head.name


# ------------------------------------------------------------------------------ user guide
@pytest.mark.mitsuba
@pytest.mark.slow
def test_raw_camera_folder_to_field_and_renders(tiny_dofp, tmp_path, monkeypatch):
    """docs/cameras.md, "From raw DoFP images to a field": raw mosaics + a nerfstudio-style
    transforms.json (fl_x, OPENCV, OpenGL axes, capture.sensor, a few frames held out as
    "test") → nesp-train (the tiny config with data.root/data.generate overrides) →
    nesp-render; s3 counts as not observed in the held-out metrics."""
    from nesp_s2l2.cli import render as render_cli
    from nesp_s2l2.cli import train as train_cli

    meta = json.loads((tiny_dofp / "transforms.json").read_text())
    folder = tmp_path / "mycam"
    (folder / "images").mkdir(parents=True)
    frames = []
    for i, fr in enumerate(meta["frames"]):
        name = f"images/frame_{i:05d}.png"
        shutil.copyfile(tiny_dofp / fr["raw_file_path"], folder / name)
        frame = {"file_path": name, "transform_matrix": fr["transform_matrix"]}
        if fr["split"] == "test":
            frame["split"] = "test"
        frames.append(frame)
    keys = ("fl_x", "fl_y", "cx", "cy", "w", "h")
    transforms = {
        **{k: meta[k] for k in keys},
        "camera_model": "OPENCV",
        **{k: 0.0 for k in ("k1", "k2", "p1", "p2")},
        "capture": {"sensor": "IMX250MZR", "white_level": 65520},
        "frames": frames,
    }
    (folder / "transforms.json").write_text(json.dumps(transforms, indent=1))

    monkeypatch.chdir(tmp_path)
    run = tmp_path / "runs" / "mycam"
    config = REPO / "configs" / "experiments" / "tiny.yaml"
    args = ["--config", str(config), "--out", str(run), "--no-progress"]
    assert train_cli.main([*args, f"data.root={folder}", "data.generate=null", *FAST]) == 0
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["s3_observed"] is False and metrics["s3_rmse"] is None
    assert metrics["eval_views"] == 2 and math.isfinite(metrics["s2_rmse"])
    out = tmp_path / "renders"
    assert render_cli.main(["--run", str(run), "--split", "test", "--out", str(out)]) == 0
    rendered = json.loads((out / "metrics.json").read_text())
    assert rendered["s3_observed"] is False and rendered["s1_rmse"] == metrics["s1_rmse"]
    for suffix in ("s0", "dop", "aolp", "panel"):
        assert (out / f"frame_00007_{suffix}.png").is_file()
    assert (out / "frame_00007.exr").is_file()
