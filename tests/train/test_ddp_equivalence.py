"""Data parallelism is exact: one DDP step on 2 processes (gloo, CPU), each on half a batch,
gives the same gradients and parameters as one process on the combined batch."""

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


def _run(out: Path, world: int) -> dict:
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
    return torch.load(out / "result.pt")


@pytest.mark.slow
def test_two_process_step_equals_one_process_on_the_combined_batch(tmp_path):
    single = _run(tmp_path / "single", 1)
    double = _run(tmp_path / "ddp", 2)
    assert single["grads"].keys() == double["grads"].keys() and single["grads"]
    for name, g in single["grads"].items():
        torch.testing.assert_close(double["grads"][name], g, rtol=1e-4, atol=1e-7, msg=name)
    for name, p in single["params"].items():
        torch.testing.assert_close(double["params"][name], p, rtol=1e-5, atol=1e-6, msg=name)
    # the step really moved the parameters (each half alone would give other gradients)
    assert max(float(g.abs().max()) for g in single["grads"].values()) > 1e-4
