"""Training on other projects' layouts: ``normalize: false`` gives back the world a copy was
exported from (so the trainer's settings in world units mean the same), and nesp-train with
``data.format`` trains on PANDORA and NeISF copies to the metrics of our own layout."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from nesp_s2l2.cli import train as train_cli
from nesp_s2l2.data import load_dataset, view_rays
from nesp_s2l2.data.formats import export_dataset
from nesp_s2l2.data.synthetic import analytic_scene

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def copies(tmp_path_factory):
    """The analytic scene, larger than a unit sphere (box half diagonal 3.1) with cameras
    beyond NeISF's bounding sphere (5 from the origin), in our layout and two others."""
    dataset = analytic_scene(size=12, radius=1.5, ring=5.0, train_azimuths=4)
    roots = {}
    for fmt in ("nesp", "pandora", "neisf"):
        roots[fmt] = tmp_path_factory.mktemp(fmt)
        export_dataset(dataset, fmt, roots[fmt])
    return dataset, roots


@pytest.mark.parametrize("fmt", ["pandora", "neisf"])
def test_normalize_false_gives_the_exported_world(copies, fmt):
    source, roots = copies
    normalized = load_dataset(roots[fmt], format=fmt)
    kept = load_dataset(roots[fmt], format=fmt, normalize=False)
    torch.testing.assert_close(kept.scene_bbox, source.scene_bbox.double(), atol=1e-5, rtol=0)
    # the format's own world is smaller: both NeISF's writer and IDR's unit sphere shrink it
    size = (normalized.scene_bbox[1] - normalized.scene_bbox[0]).norm()
    assert size < 0.75 * (source.scene_bbox[1] - source.scene_bbox[0]).norm()
    for split, views in source.splits.items():
        assert [v.name for v in kept.splits[split]] == [v.name for v in normalized.splits[split]]
        for a, b in zip(views, kept.splits[split], strict=True):
            ra, rb = view_rays(a, torch.float64), view_rays(b, torch.float64)
            torch.testing.assert_close(rb.origins, ra.origins, atol=1e-5, rtol=0)
            torch.testing.assert_close(rb.directions, ra.directions, atol=1e-5, rtol=0)


def test_unknown_reader_option_is_one_line(copies):
    _, roots = copies
    with pytest.raises(ValueError, match=r"^format 'neisf': unknown options \['normalise'\]"):
        load_dataset(roots["neisf"], format="neisf", normalise=False)


def _train(out: Path, root: Path, *extra: str) -> dict:
    rc = train_cli.main(
        [
            "--config",
            "configs/experiments/tiny.yaml",
            "--out",
            str(out),
            "--no-progress",
            f"data.root={root}",
            "data.generate=null",
            "train.steps=24",
            "train.eval_every=0",
            "train.threads=1",
            "train.seed=0",
            *extra,
        ]
    )
    assert rc == 0
    return json.loads((out / "metrics.json").read_text())


@pytest.mark.slow
def test_nesp_train_on_pandora_and_neisf_copies_matches_our_layout(copies, tmp_path, monkeypatch):
    """Equal settings and seed: our layout, and the PANDORA / NeISF copies read in the world
    they were exported from, reach the same s0 PSNR (PANDORA: RGBE's 1 % quantisation; NeISF:
    float32, the world scaled and scaled back). Neither copy holds s3, so their stokes_psnr is
    scored on s0..s2 only and is not compared."""
    monkeypatch.chdir(REPO)
    _, roots = copies
    ours = _train(tmp_path / "nesp", roots["nesp"], "data.format=nesp")
    for fmt in ("pandora", "neisf"):
        got = _train(
            tmp_path / fmt, roots[fmt], f"data.format={fmt}", "data.format_options.normalize=false"
        )
        assert got["s0_psnr"] == pytest.approx(ours["s0_psnr"], abs=0.3), fmt
        assert got["s1_rmse"] == pytest.approx(ours["s1_rmse"], rel=0.1, abs=0.01), fmt
        assert got["s3_rmse"] is None and ours["s3_rmse"] is not None  # no s3 in the copy
    # the normalized PANDORA world trains too (world-unit settings: its metrics differ a little).
    # Measured (2-core CPU, seed 0): 12.99 dB (seeds 1, 2: 13.10, 13.09), ours 13.25; one step
    # gives 8.4 dB: the bound says it learned.
    got = _train(tmp_path / "pandora_unit", roots["pandora"], "data.format=pandora")
    assert got["s0_psnr"] > 12.5 and got["s0_psnr"] == pytest.approx(ours["s0_psnr"], abs=1.0)
