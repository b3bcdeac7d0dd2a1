"""Data parallelism is exact: one DDP step on 2 processes (gloo, CPU), each on half a batch,
gives the same gradients and parameters as one process on the combined batch; and the real
``Trainer.train_step`` under DDP draws different rays on each rank yet keeps every rank's
parameters identical (the gradients are averaged through the DDP wrapper)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

WORKER = Path(__file__).with_name("ddp_worker.py")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run(out: Path, world: int) -> Path:
    out.mkdir()
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "MASTER_ADDR": "127.0.0.1",
        "MASTER_PORT": str(_free_port()),
        "WORLD_SIZE": str(world),
    }
    procs = [
        subprocess.Popen(
            [sys.executable, str(WORKER), "--out", str(out), "--world", str(world)],
            env={**env, "RANK": str(r), "LOCAL_RANK": str(r)},
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for r in range(world)
    ]
    logs = [p.communicate(timeout=240)[0] for p in procs]
    assert [p.returncode for p in procs] == [0] * world, "\n".join(logs)[-4000:]
    return out


@pytest.fixture(scope="module")
def ddp_run(tmp_path_factory) -> Path:
    return _run(tmp_path_factory.mktemp("ddp") / "run", 2)


@pytest.mark.slow
def test_two_process_step_equals_one_process_on_the_combined_batch(tmp_path, ddp_run):
    single = torch.load(_run(tmp_path / "single", 1) / "result.pt")
    double = torch.load(ddp_run / "result.pt")
    assert single["grads"].keys() == double["grads"].keys() and single["grads"]
    for name, g in single["grads"].items():
        torch.testing.assert_close(double["grads"][name], g, rtol=1e-4, atol=1e-7, msg=name)
    for name, p in single["params"].items():
        torch.testing.assert_close(double["params"][name], p, rtol=1e-5, atol=1e-6, msg=name)
    # the step really moved the parameters (each half alone would give other gradients)
    assert max(float(g.abs().max()) for g in single["grads"].values()) > 1e-4


@pytest.mark.slow
def test_trainer_steps_under_ddp_draw_different_rays_and_keep_ranks_identical(ddp_run):
    ranks = [torch.load(ddp_run / f"trainer{r}.pt") for r in range(2)]
    for r in ranks:  # each rank its share of train.batch_rays = 64
        assert [len(idx) for idx in r["drawn"]] == [32, 32]
    for a, b in zip(ranks[0]["drawn"], ranks[1]["drawn"], strict=True):
        assert not torch.equal(a, b)  # the ranks see different rays ...
    assert ranks[0]["losses"] != ranks[1]["losses"]  # ... and so different local losses
    for name, before in ranks[0]["before"].items():
        torch.testing.assert_close(ranks[1]["before"][name], before, rtol=0, atol=0, msg=name)
        # ... yet identical parameters after two Adam steps: the gradients were averaged
        torch.testing.assert_close(
            ranks[1]["after"][name], ranks[0]["after"][name], rtol=0, atol=1e-7, msg=name
        )
    moved = max(
        float((r - b).abs().max())
        for r, b in zip(ranks[0]["after"].values(), ranks[0]["before"].values(), strict=True)
    )
    assert moved > 1e-4
