"""Sharded generation: N processes render disjoint views into one folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from data_gen.config import parse_config
from data_gen.dataset import generate
from data_gen.flags import parse_shard
from nesp_s2l2.io.exr import read_stokes_exr

pytestmark = pytest.mark.mitsuba


def _frames(out):
    return json.loads((out / "transforms.json").read_text())["frames"]


def test_two_shards_equal_one_run(tmp_path, make_config):
    groups = [{"split": "train", "placement": "orbit", "count": 5, "elevation_deg": 0}]
    cfg = parse_config(make_config(cameras={**make_config()["cameras"], "groups": groups}))
    single = tmp_path / "single"
    generate(cfg, single, previews=False, progress=False)

    sharded = tmp_path / "sharded"
    first = generate(cfg, sharded, previews=False, progress=False, shard=(1, 2))
    assert first.views_rendered == 2 and not first.complete
    assert not (sharded / "transforms.json").exists()  # written only once all views exist
    second = generate(cfg, sharded, previews=False, progress=False, shard=(0, 2))
    assert second.views_rendered == 3 and second.complete

    assert _frames(sharded) == _frames(single)
    for frame in _frames(single):
        a = read_stokes_exr(single / frame["file_path"])
        b = read_stokes_exr(sharded / frame["file_path"])
        np.testing.assert_array_equal(a, b)  # same per-view seeds → identical renders


def test_shard_refuses_overwrite_and_bad_values(tmp_path, make_config):
    cfg = parse_config(make_config())
    with pytest.raises(ValueError, match="--overwrite cannot be combined with --shard"):
        generate(cfg, tmp_path / "x", overwrite=True, shard=(0, 2), progress=False)
    for bad in ("2/2", "a/b", "1", "-1/3", "0/0"):
        with pytest.raises(ValueError, match="--shard"):
            parse_shard(bad)
    assert parse_shard("1/3") == (1, 3)


@pytest.mark.slow
def test_cli_shards_from_torchrun_environment(tmp_path):
    """Two concurrent `nesp-datagen` processes with RANK/WORLD_SIZE, as torchrun sets them."""
    out = tmp_path / "ds"
    procs = []
    for rank in range(2):
        env = dict(os.environ, RANK=str(rank), WORLD_SIZE="2")
        cmd = [sys.executable, "-m", "data_gen.cli", "--config", "tiny", "--out", str(out)]
        cmd += ["--quiet", "--no-previews", "--variant", "scalar_spectral_polarized"]
        procs.append(subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True))
    logs = [p.communicate(timeout=300)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], logs
    assert all("[shard" in log for log in logs)
    frames = _frames(out)
    assert len(frames) == 9 and all((out / f["file_path"]).is_file() for f in frames)
