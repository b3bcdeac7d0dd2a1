"""One study runner: plan → reuse-or-train → collect, for every experiment that trains several
runs (the seam demo, the sweep, the spectral evidence, the DoFP study).

A study is a list of :class:`PlannedRun` (a name, an experiment config file plus
``key.sub=value`` overrides, a run folder, optionally a loaded dataset). :func:`run_study`

1. *plans*: a run whose folder holds a finished run of exactly its config is reused
   (:func:`nesp_s2l2.train.runs.run_is_finished`), the others are to train (``retrain``: all);
2. *trains* those, either in this process one after another
   (:func:`nesp_s2l2.train.runs.train_or_reuse`, which also resumes an interrupted run), or as
   ``nesp-train --reuse`` subprocesses side by side with a live progress bar each
   (:func:`nesp_s2l2.train.parallel.train_in_subprocesses`, ``jobs`` at a time);
3. *collects* every run, reused or trained: its ``metrics.json`` and its model in eval mode,
   as a :class:`~nesp_s2l2.train.runs.TrainedRun` keyed by the run's name.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.train.config import ExperimentConfig, load_config
from nesp_s2l2.train.parallel import TrainJob, train_in_subprocesses
from nesp_s2l2.train.runs import TrainedRun, load_trained_model, run_is_finished, train_or_reuse

__all__ = ["PlannedRun", "runs_to_train", "run_study"]


@dataclass
class PlannedRun:
    """One run of a study: ``nesp-train --config <config> --out <run_dir> <overrides>``."""

    name: str
    config: str | Path  # experiment config file
    run_dir: Path
    overrides: list[str] = field(default_factory=list)
    dataset: PolarDataset | None = None  # already loaded (in-process training only)

    def experiment_config(self) -> ExperimentConfig:
        """The resolved config of this run (raises ``ValueError`` naming a bad override)."""
        return load_config(self.config, list(self.overrides))


def runs_to_train(runs: list[PlannedRun], retrain: bool = False) -> list[PlannedRun]:
    """The runs of ``runs`` with no finished run of exactly their config in their folder
    (every run when ``retrain``)."""
    if retrain:
        return list(runs)
    return [r for r in runs if not run_is_finished(r.experiment_config(), r.run_dir)]


def _collect(run: PlannedRun, device: str | None, reused: bool) -> TrainedRun:
    _, model = load_trained_model(run.run_dir, device)
    metrics = json.loads((run.run_dir / "metrics.json").read_text())
    return TrainedRun(run.run_dir, metrics, model, reused)


def run_study(
    runs: list[PlannedRun],
    jobs: int | None = None,
    progress: bool = True,
    retrain: bool = False,
    device: str | None = None,
    announce: str | None = None,
    on_run: Callable[[PlannedRun, TrainedRun], None] | None = None,
    desc: str = "study",
) -> dict[str, TrainedRun]:
    """Reuse or train every run of ``runs`` and collect them; returns ``{name: TrainedRun}``
    in the order of ``runs`` (``reused``: nothing was trained for it in this call).

    Args:
        jobs: None — train in this process, one run after another (each with its
            ``dataset`` when given; an interrupted run resumes from its checkpoint), with one
            progress bar over the runs; N — train as ``nesp-train`` subprocesses, N at a time
            (at least 1; one CPU thread each when N > 1; on CUDA use 1), each with its own live
            progress bar.
        retrain: train every run again (its folder is emptied first).
        device: where subprocess-trained and reused models are loaded (default: each run's
            ``train.device``).
        announce: a log prefix; when given, each reused run is printed as
            ``[<announce>] reusing the finished run <dir> (--retrain to train again)``.
        on_run: called with each run and its result as soon as it is collected (in-process:
            right after it trained).
        desc: the label of the in-process progress bar.
    """
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise ValueError(f"study: run names must be unique, got {names}")
    todo = runs_to_train(runs, retrain)
    to_train = {r.name for r in todo}
    if announce:
        for run in runs:
            if run.name not in to_train:
                print(
                    f"[{announce}] reusing the finished run {run.run_dir} "
                    "(--retrain to train again)"
                )
    in_process = jobs is None
    if not in_process:
        if retrain:
            for run in todo:
                shutil.rmtree(run.run_dir, ignore_errors=True)
        jobs_ = [TrainJob(r.name, str(r.config), r.run_dir, list(r.overrides)) for r in todo]
        train_in_subprocesses(jobs_, max(1, jobs), progress)
    done: dict[str, TrainedRun] = {}
    bar = tqdm(runs, desc=desc, unit="run", disable=not progress or not in_process)
    for run in bar:
        bar.set_postfix_str(run.name)
        if run.name in to_train and in_process:
            config = run.experiment_config()
            done[run.name] = train_or_reuse(config, run.run_dir, run.dataset, retrain=retrain)
        else:
            done[run.name] = _collect(run, device, reused=run.name not in to_train)
        if on_run is not None:
            on_run(run, done[run.name])
    return done
