"""Data-parallel training: torchrun with 2 processes (gloo on CPU) writes the same run files,
with world_size = 2."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_torchrun_two_processes(tmp_path):
    bindir = Path(sys.executable).parent
    torchrun = bindir / "torchrun" if (bindir / "torchrun").is_file() else shutil.which("torchrun")
    train = (
        bindir / "nesp-train" if (bindir / "nesp-train").is_file() else shutil.which("nesp-train")
    )
    if not torchrun or not train:
        pytest.skip("torchrun / nesp-train console scripts not found")
    run = tmp_path / "run"
    cmd = [
        str(torchrun),
        "--nproc_per_node=2",
        "--no-python",
        str(train),
        "--config",
        "configs/experiments/tiny.yaml",
        "--out",
        str(run),
        "--no-progress",
        f"data.root={tmp_path / 'data'}",
        "train.steps=12",
        "train.eval_every=0",
        "train.threads=1",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["world_size"] == 2 and metrics["steps"] == 12
    assert math.isfinite(metrics["s0_psnr"]) and math.isfinite(metrics["samples_per_second"])
    assert (run / "config.yaml").is_file() and (run / "checkpoints" / "last.pt").is_file()
