"""Train several runs side by side as ``nesp-train --reuse`` subprocesses, with one live
progress bar per run (step, loss, training seconds against the budget), read from each run's
``train_log.jsonl``.

On a 2-core CPU, two single-thread runs side by side use the cores better than two-thread
runs one after the other; on CUDA run one at a time (``parallel=1``).
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from nesp_s2l2.io.commands import console_script
from nesp_s2l2.train.config import load_config

__all__ = ["TrainJob", "train_in_subprocesses"]


@dataclass
class TrainJob:
    """One run: ``nesp-train --config <config> --out <run_dir> --reuse <overrides>``."""

    name: str
    config: str
    run_dir: Path
    overrides: list[str] = field(default_factory=list)


class _LogFollower:
    """Reads the records appended to a ``train_log.jsonl`` since the last call (a file that
    was started afresh is read from its beginning)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0

    def new_records(self) -> list[dict]:
        try:
            size = self.path.stat().st_size
        except FileNotFoundError:
            return []
        if size < self.offset:
            self.offset = 0
        with open(self.path, "rb") as fh:
            fh.seek(self.offset)
            data = fh.read()
        complete = data[: data.rfind(b"\n") + 1]
        self.offset += len(complete)
        records = []
        for line in complete.splitlines():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        return records


class _ProgressBar:
    """One job's bar: training seconds against ``train.max_seconds`` when set, else steps."""

    def __init__(self, job: TrainJob, position: int, enabled: bool) -> None:
        cfg = load_config(job.config, job.overrides).train
        self.by_seconds = bool(cfg.max_seconds)
        self.steps = cfg.steps
        total = float(cfg.max_seconds) if self.by_seconds else float(cfg.steps)
        self.bar = tqdm(
            total=total,
            desc=f"{job.name:>10}",
            unit="s" if self.by_seconds else "step",
            position=position,
            leave=True,
            disable=not enabled,
            dynamic_ncols=True,
            mininterval=1.0,
            bar_format="{desc}: {percentage:3.0f}%|{bar:20}| {n:.0f}/{total:.0f} {unit} {postfix}",
        )
        self.follower = _LogFollower(job.run_dir / "train_log.jsonl")
        self.status = ""

    def refresh(self, note: str = "") -> None:
        last = None
        for rec in self.follower.new_records():
            if "step" in rec and "loss" in rec:
                last = rec
        if last is not None:
            done = last["elapsed"] if self.by_seconds else last["step"]
            self.bar.n = min(done, self.bar.total)
            self.status = f"step {last['step']}, loss {last['loss']:.2e}"
        if last is not None or note:
            self.bar.set_postfix_str(", ".join(filter(None, (self.status, note))), refresh=False)
            self.bar.refresh()

    def close(self, note: str) -> None:
        self.refresh(note)
        self.bar.close()


def train_in_subprocesses(jobs: list[TrainJob], parallel: int = 2, progress: bool = True) -> None:
    """Run ``jobs``, ``parallel`` at a time (with ``train.threads=1`` each when > 1); each
    job's output goes to ``<run_dir>.log``. Raises ``RuntimeError`` naming the job and its log
    when one fails (the others are stopped)."""
    exe = console_script("nesp-train")
    threads = ["train.threads=1"] if parallel > 1 else []
    pending = list(enumerate(jobs))
    running: dict[int, tuple[subprocess.Popen, _ProgressBar, object]] = {}
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    try:
        while pending or running:
            while pending and len(running) < max(1, parallel):
                i, job = pending.pop(0)
                job.run_dir.parent.mkdir(parents=True, exist_ok=True)
                cmd = [
                    *exe,
                    "--config",
                    job.config,
                    "--out",
                    str(job.run_dir),
                    "--reuse",
                    "--no-progress",
                    *job.overrides,
                    *threads,
                ]
                bar = _ProgressBar(job, len(running), progress)
                bar.bar.write(f"[train] {job.name}: {' '.join(cmd)}")
                log = open(f"{job.run_dir}.log", "w")  # noqa: SIM115 (closed with the process)
                proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
                running[i] = (proc, bar, log)
            time.sleep(1.0)
            for i, (proc, bar, log) in list(running.items()):
                bar.refresh()
                if proc.poll() is None:
                    continue
                log.close()
                del running[i]
                job = jobs[i]
                if proc.returncode != 0:
                    bar.close(f"failed ({proc.returncode})")
                    raise RuntimeError(
                        f"nesp-train for {job.name} failed ({proc.returncode}); see "
                        f"{job.run_dir}.log"
                    )
                bar.close("done")
    finally:
        for proc, bar, log in running.values():
            proc.terminate()
            proc.wait()
            log.close()
            bar.bar.close()
