"""The simulated-capture study (scripts/dofp_capture_study.py) end to end on the tiny scene:
one render, its capture (nesp-datagen --renders-from), perfect-Stokes and DoFP runs side by
side, the table and both figures; a second call reuses every run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nesp_s2l2.experiments.dofp_capture import capture_data_config, run_dofp_study

REPO = Path(__file__).resolve().parents[2]
FAST = (
    "train.steps=8",
    "train.eval_every=0",
    "train.bare_mlp_every=0",
    "train.checkpoint_every=0",
)


def test_capture_data_config_only_adds_the_camera(tmp_path):
    import yaml

    path = capture_data_config(REPO / "configs/data/tiny.yaml", 0.25, tmp_path / "c.yaml")
    values = yaml.safe_load(path.read_text())
    source = yaml.safe_load((REPO / "configs/data/tiny.yaml").read_text())
    assert values["capture"] == {"kind": "dofp", "exposure": 0.25}
    assert {k: v for k, v in values.items() if k != "capture"} == source


@pytest.mark.mitsuba
@pytest.mark.slow
def test_dofp_study_on_the_tiny_scene(tmp_path, monkeypatch):
    pytest.importorskip("polanalyser", reason="needs the [dofp] extra (OpenCV)")
    monkeypatch.chdir(REPO)
    kwargs = dict(
        out=tmp_path / "study",
        config="configs/experiments/tiny.yaml",
        data_config="configs/data/tiny.yaml",
        clean_root=tmp_path / "clean",
        capture_root=tmp_path / "capture",
        heads=("s2l2",),
        full_exposure=1.0,
        exposures=(1.0,),
        sweep_seconds=30.0,
        overrides=FAST,
        progress=False,
    )
    summary = run_dofp_study(**kwargs)
    meta = json.loads((tmp_path / "capture_e1" / "transforms.json").read_text())
    assert meta["capture"]["exposure"] == 1.0 and "raw_file_path" in meta["frames"][0]
    by_data = {r["data"]: r for r in summary["full"]}
    assert by_data["dofp"]["s3_rmse"] is None and by_data["dofp"]["s3_observed"] is False
    assert by_data["perfect"]["s3_rmse"] > 0 and by_data["perfect"]["s3_observed"] is True
    assert len(summary["sweep"]) == 2
    # nothing saturates in the tiny scene at exposure 1: the unsaturated scores are the scores
    unsat = summary["full_unsaturated"]
    assert set(unsat) == {"perfect_s2l2", "dofp_s2l2"}
    for r in summary["full"]:
        name = f"{r['data']}_{r['head']}"
        assert unsat[name]["pixels_kept"] == 1.0
        assert unsat[name]["s0_psnr"] == pytest.approx(r["s0_psnr"], abs=1e-9)
    table = (tmp_path / "study" / "summary.md").read_text()
    s3_row = next(line for line in table.splitlines() if line.startswith("| s3 RMSE"))
    assert s3_row.count("not observed") == 1  # the DoFP run; the perfect one has a number
    error = summary["capture_error"]["1"]  # the noisy capture itself vs its clean Stokes
    assert 0 < error["s1_rmse"] < 0.5 and 0 < error["s2_rmse"] < 0.5
    for name in ("dofp_exposure.png", "dofp_seam.png"):
        assert (tmp_path / "study" / name).stat().st_size > 0
    logs = sorted((tmp_path / "study").rglob("train_log.jsonl"))
    assert len(logs) == 4
    before = [p.stat().st_mtime_ns for p in logs]
    again = run_dofp_study(**kwargs)  # every run is reused
    assert [p.stat().st_mtime_ns for p in logs] == before
    assert again["full"] == summary["full"]
