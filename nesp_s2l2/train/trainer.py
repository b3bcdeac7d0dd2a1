"""The training loop: batches from a :class:`nesp_s2l2.data.batches.RayBatcher` (rays made
for the drawn pixels only, :class:`nesp_s2l2.data.rays.SplitRays`) → the
model's loss → Adam at the scheduled learning rate (:func:`nesp_s2l2.train.schedule.lr_at`),
with logging and a progress bar, periodic quick evaluations, checkpoints (resume) and
data-parallel training (torch.distributed; ``torchrun`` sets ``WORLD_SIZE``/``RANK``; gloo on
CPU, nccl on CUDA).

The loop owns no model policy: it runs the model's training callbacks
(:meth:`PolarRadianceModel.get_training_callbacks`, each tagged with its
:class:`~nesp_s2l2.model.TrainingCallbackLocation`: the occupancy grid's schedule before each
step, full sampling after training) and calls its loss (with its own weights) and its
:meth:`~PolarRadianceModel.train_stats`. Optional measurements (the bare-MLP throughput probe,
time snapshots; :mod:`nesp_s2l2.train.callbacks`) return callbacks of the same kind, run
after the model's; ``metrics.json`` is assembled by :mod:`nesp_s2l2.train.run_metrics`.

The step timer (``elapsed``, the ``train.max_seconds`` budget, the lr schedule's progress) is
the wall clock, or with ``train.clock: process`` this process's CPU time
(``time.process_time``: a budget of that many seconds of its own computation on a machine
other jobs share; use ``train.threads=1``, as the CPU time of several threads adds up).

A spectral model (``model.spectral``) trains on (ray, band) pairs; a band-as-channel model
on the training bands (``data.bands_nm``) as colour channels.

Run folder layout (self-contained: ``data.root`` and ``data.generate`` are saved as absolute
paths, so the folder is read the same from any working directory)::

    <run_dir>/config.yaml                resolved config
    <run_dir>/checkpoints/last.pt        model, optimizer, grid, step, RNG states, counters
    <run_dir>/checkpoints/previous.pt    the checkpoint before it (fallback when last.pt is damaged)
    <run_dir>/metrics.json               final held-out metrics + timing
    <run_dir>/train_log.jsonl            one line per progress update / quick evaluation
    <run_dir>/.nesp_run.json             manifest: the experiment's fingerprint
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import torch
from tqdm import tqdm

from nesp_s2l2.data.batches import RayBatcher
from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.data.rays import SplitRays
from nesp_s2l2.data.spectral import band_indices, select_bands
from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.io.atomic import write_json_atomic
from nesp_s2l2.model import TrainingCallbackLocation, adam, stokes_loss
from nesp_s2l2.train.callbacks import Measurement
from nesp_s2l2.train.checkpoints import (
    checkpoint_path,
    load_run_checkpoint,
    save_checkpoint,
)
from nesp_s2l2.train.config import ExperimentConfig, config_to_dict
from nesp_s2l2.train.data_parallel import init_process_group, max_over_ranks, wrap_ddp
from nesp_s2l2.train.devices import resolve_device
from nesp_s2l2.train.experiment import model_of, training_bands
from nesp_s2l2.train.identity import run_config, start_run_folder
from nesp_s2l2.train.run_metrics import EvalSplit, eval_split, quick_metrics, run_metrics
from nesp_s2l2.train.schedule import lr_at
from nesp_s2l2.train.snapshots import StepSnapshots, TimeSnapshots
from nesp_s2l2.train.throughput import ThroughputProbe

__all__ = ["Trainer", "default_measurements"]


def default_measurements(config: ExperimentConfig) -> list[Measurement]:
    """The measurements a config asks for: the bare-MLP throughput probe every
    ``train.bare_mlp_every`` steps (off when 0), the model snapshots at
    ``train.snapshot_seconds`` and ``train.snapshot_steps`` (none when empty)."""
    every = config.train.bare_mlp_every
    measurements: list[Measurement] = [ThroughputProbe(every)] if every > 0 else []
    if config.train.snapshot_seconds:
        measurements.append(TimeSnapshots(config.train.snapshot_seconds))
    if config.train.snapshot_steps:
        measurements.append(StepSnapshots(config.train.snapshot_steps))
    return measurements


class Trainer:
    """Fit a :class:`PolarRadianceModel` to a dataset and write a run folder.

    Args:
        config: the experiment (its relative ``data.root`` / ``data.generate`` are taken
            from the current working directory and saved absolute).
        run_dir: output folder.
        dataset: an already loaded dataset (default: :func:`prepare_dataset` of ``config.data``).
        resume: continue from the run folder's checkpoint (``last.pt``, or ``previous.pt``
            when ``last.pt`` is damaged).
        progress: show a tqdm progress bar.
        measurements: measurements riding along (default: :func:`default_measurements` of
            the config).
    """

    def __init__(
        self,
        config: ExperimentConfig,
        run_dir: str | os.PathLike,
        dataset: PolarDataset | None = None,
        resume: bool = False,
        progress: bool = True,
        measurements: list[Measurement] | None = None,
    ) -> None:
        config = run_config(config)
        self.config = config
        self.run_dir = Path(run_dir)
        self.world_size = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.device = resolve_device(config.train.device)
        self.clock = time.perf_counter if config.train.clock == "wall" else time.process_time
        if config.train.threads:
            torch.set_num_threads(config.train.threads)
        self.distributed = self.world_size > 1
        if self.distributed:
            init_process_group(self.device)
        self.is_main = self.rank == 0
        self.show_progress = progress and self.is_main
        self.dataset = dataset if dataset is not None else prepare_dataset(config.data, self.rank)
        self.spectral = config.model.spectral
        self.train_wavelengths = training_bands(config, self.dataset)
        if self.train_wavelengths is not None and not self.spectral:  # band-as-channel
            self.dataset = select_bands(self.dataset, self.train_wavelengths, "data.bands_nm")
        self.channels = 1 if self.spectral else len(self.dataset.channels)
        torch.manual_seed(config.train.seed)  # identical initial weights on every rank
        self.model = model_of(
            config,
            self.dataset.scene_bbox,
            self.channels,
            self.train_wavelengths if self.spectral else None,
        ).to(self.device)
        self.optimizer = adam(self.model.optimizer_groups(), config.train.lr)
        self.ddp = wrap_ddp(self.model, self.device) if self.distributed else None
        # made when drawn: the training rays are never all held (data/rays.py, SplitRays)
        self.rays = SplitRays.of_split(self.dataset, config.data.train_split).to(self.device)
        # Ray choice differs per rank; grid updates use the same seed everywhere.
        self.ray_gen = torch.Generator(device=self.device).manual_seed(
            config.train.seed * 1000 + self.rank + 1
        )
        self.grid_gen = torch.Generator(device=self.device).manual_seed(config.train.seed + 7)
        lam = self.train_wavelengths if self.spectral else None  # (ray, band) batches
        self.batcher = RayBatcher(
            self.rays,
            config.train.batch_rays // self.world_size,
            self.ray_gen,
            band_channels=None
            if lam is None
            else band_indices(self.dataset.wavelengths_nm, lam, "bands"),
            band_nm=lam,
            bands_per_ray=config.train.bands_per_ray,
            split=config.data.train_split,
            error_share=config.train.error_sampling,
            error_tile=config.train.error_tile,
        )
        self.step = 0
        self.elapsed = 0.0  # training seconds so far (all sessions), evaluation excluded
        self.samples = 0  # network evaluations (this rank) so far
        self.rays_done = 0
        self.losses: list[float] = []
        self.step_samples, self.step_seconds = 0, 0.0  # of the last step
        if measurements is None:
            measurements = default_measurements(config)
        self.measurements = list(measurements)
        self.callbacks = self.model.get_training_callbacks(self.grid_gen)
        for m in self.measurements:
            self.callbacks += m.get_training_callbacks(self)
        self._keep_previous = True  # False after falling back from a damaged last.pt
        if resume:
            self._load()
        if self.is_main:
            start_run_folder(self.run_dir, config, fresh=not resume)

    # ---------------------------------------------------------------- checkpoints
    def _state(self) -> dict:
        return {
            "step": self.step,
            "elapsed": self.elapsed,
            "samples": self.samples,
            "rays_done": self.rays_done,
            "losses": self.losses,
            "callbacks": {m.name: m.state_dict() for m in self.measurements},
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "ray_gen": self.ray_gen.get_state(),
            "grid_gen": self.grid_gen.get_state(),
            "config": config_to_dict(self.config),
            "channels": self.channels,
            "wavelengths_nm": self.train_wavelengths if self.spectral else None,
            "scene_bbox": torch.as_tensor(self.dataset.scene_bbox).cpu(),
            "world_size": self.world_size,
            "error_tiles": None
            if self.batcher.error_tiles is None
            else self.batcher.error_tiles.state_dict(),
        }

    def save(self) -> None:
        """Write ``last.pt`` (the one it replaces becomes ``previous.pt``)."""
        if self.is_main:
            save_checkpoint(checkpoint_path(self.run_dir), self._state(), self._keep_previous)
            self._keep_previous = True

    def _load(self) -> None:
        state, path = load_run_checkpoint(self.run_dir, map_location=self.device)
        self._keep_previous = path == checkpoint_path(self.run_dir)
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.step = int(state["step"])
        self.elapsed = float(state["elapsed"])
        self.samples = int(state["samples"])
        self.rays_done = int(state["rays_done"])
        self.losses = list(state["losses"])
        saved = state.get("callbacks", {})
        for m in self.measurements:
            if m.name in saved:
                m.load_state_dict(saved[m.name])
        # Generator states are CPU byte tensors for every device.
        if self.world_size == int(state.get("world_size", 1)):
            self.ray_gen.set_state(state["ray_gen"].cpu())
        self.grid_gen.set_state(state["grid_gen"].cpu())
        if self.batcher.error_tiles is not None and state.get("error_tiles") is not None:
            self.batcher.error_tiles.load_state_dict(state["error_tiles"])

    # ---------------------------------------------------------------- training
    def _log(self, record: dict) -> None:
        if self.is_main:
            with open(self.run_dir / "train_log.jsonl", "a") as fh:
                fh.write(json.dumps(record) + "\n")

    def _synced_seconds(self, seconds: float) -> float:
        """The step's duration, the slowest rank's under DDP: the lr schedule and the end of
        training follow ``elapsed``, which must agree on every rank (else all-reduce hangs)."""
        return max_over_ranks(seconds, self.device) if self.distributed else seconds

    def _run_callbacks(self, location: TrainingCallbackLocation) -> None:
        for callback in self.callbacks:
            callback.run_callback_at_location(self.step, location)

    def progress(self) -> float:
        """Share of the budget used: the further of steps and seconds."""
        p = self.step / self.config.train.steps
        if self.config.train.max_seconds:
            p = max(p, self.elapsed / self.config.train.max_seconds)
        return p

    def resolution_factor(self) -> int:
        """The coarse-to-fine stage's factor f at the budget's current share
        (:meth:`progress`): the first stage of ``train.coarse_to_fine`` whose share is not
        yet reached, else 1 (full resolution)."""
        p = self.progress()
        return next((f for f, until in self.config.train.coarse_to_fine if p < until), 1)

    def train_step(self) -> float:
        """One optimizer step on the batcher's next batch (this rank's share of
        ``train.batch_rays``, at the coarse-to-fine stage's resolution); returns the loss. The
        caller runs the callbacks before it."""
        batch = self.batcher.next_train(self.step, self.resolution_factor())
        net = self.ddp if self.ddp is not None else self.model
        pred, stats = net(
            batch.origins,
            batch.directions,
            batch.camera_frames,
            True,
            self.batcher.generator,
            batch.wavelengths,
        )
        loss = self.model.loss(pred, batch.target, batch.mask, stats)
        if self.batcher.error_tiles is not None:  # each ray's own loss, for the error tiles
            weights, target = self.model.loss_weights, batch.target
            self.batcher.observe(stokes_loss(pred.detach(), target, weights, batch.mask, True))
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        lr = lr_at(self.config, self.progress(), self.step)
        for group in self.optimizer.param_groups:  # a learned encoding's at its own scale
            group["lr"] = lr * group.get("lr_scale", 1.0)
        self.optimizer.step()
        self.samples += stats["samples"]
        self.rays_done += len(batch)
        return float(loss.detach())

    def _bar_shown(self) -> bool | None:
        """The render bars of the evaluations: on a terminal only (None) when this run shows
        progress, else none (False: ``progress=False``, ``nesp-train --no-progress``)."""
        return None if self.show_progress else False

    def eval_split(self) -> EvalSplit:
        """The views of the eval split, as :func:`nesp_s2l2.train.run_metrics.eval_split`."""
        return eval_split(self.config, self.dataset, self.spectral, self.train_wavelengths)

    def quick_eval(self) -> dict | None:
        """s0 and Stokes PSNR on the eval split's first view (main rank; None elsewhere)."""
        split = self.eval_split()
        if not split.views or not self.is_main:
            return None
        m = quick_metrics(self.config, self.model, split, self.device, self._bar_shown())
        return {"step": self.step, "elapsed": self.elapsed, **m}

    def train(self) -> dict:
        """Train until the budget is spent, then evaluate and write ``metrics.json``.

        Ctrl-C saves the last checkpoint (atomically) and re-raises ``KeyboardInterrupt``.
        """
        cfg = self.config
        bar = tqdm(
            total=cfg.train.steps,
            initial=self.step,
            disable=not self.show_progress,
            desc=f"train {cfg.model.head}",
            unit="step",
            dynamic_ncols=True,
        )
        clock, where = self.clock, TrainingCallbackLocation
        window_t, window_rays, window_samples = clock(), 0, 0
        try:
            while self.progress() < 1.0:
                t0 = clock()
                self._run_callbacks(where.BEFORE_TRAIN_ITERATION)
                samples_before = self.samples
                loss = self.train_step()
                self.step += 1
                self.step_seconds = self._synced_seconds(clock() - t0)
                self.elapsed += self.step_seconds
                self.step_samples = self.samples - samples_before
                window_rays += cfg.train.batch_rays
                window_samples += self.step_samples
                self._run_callbacks(where.AFTER_TRAIN_ITERATION)
                last_step = self.progress() >= 1.0
                if self.step % cfg.train.log_every == 0 or self.step == 1 or last_step:
                    self.losses.append(loss)
                    dt = max(clock() - window_t, 1e-9)
                    record = {
                        "step": self.step,
                        "loss": loss,
                        "rays_per_s": window_rays / dt,
                        "samples_per_ray": window_samples / max(window_rays / self.world_size, 1),
                        "occupied": self.model.train_stats()["occupied_fraction"],
                        "lr": self.optimizer.param_groups[0]["lr"],
                        "elapsed": self.elapsed,
                    }
                    self._log(record)
                    bar.set_postfix(
                        loss=f"{loss:.2e}",
                        rays_s=f"{record['rays_per_s']:.0f}",
                        spr=f"{record['samples_per_ray']:.1f}",
                        occ=f"{record['occupied']:.2f}",
                    )
                    window_t, window_rays, window_samples = clock(), 0, 0
                bar.update(1)
                if cfg.train.checkpoint_every and self.step % cfg.train.checkpoint_every == 0:
                    self.save()
                if cfg.train.eval_every and self.step % cfg.train.eval_every == 0:
                    q = self.quick_eval()
                    if q is not None:
                        self._log({"eval": q})
                        bar.write(
                            f"[step {self.step}] eval view 0: s0 PSNR {q['s0_psnr']:.2f} dB, "
                            f"Stokes PSNR {q['stokes_psnr']:.2f} dB"
                        )
                    window_t = clock()
        except KeyboardInterrupt:
            bar.close()
            self.save()
            if self.is_main:
                print(
                    f"\n[nesp-train] interrupted at step {self.step}; checkpoint saved to "
                    f"{checkpoint_path(self.run_dir)} (continue with --resume)",
                    flush=True,
                )
            raise
        bar.close()
        self._run_callbacks(where.AFTER_TRAIN)
        self.save()
        return self.finish()

    def finish(self) -> dict:
        """Evaluate on the eval split, add the measurements' entries, write
        ``metrics.json`` (:func:`nesp_s2l2.train.run_metrics.run_metrics`)."""
        metrics: dict = {}
        if self.is_main:
            counters = {"steps": self.step, "elapsed": self.elapsed, "samples": self.samples}
            counters.update(rays=self.rays_done, world_size=self.world_size, losses=self.losses)
            split = self.eval_split()
            metrics = run_metrics(
                self.config,
                self.model,
                split,
                self.device,
                counters,
                self.train_wavelengths,
                self._bar_shown(),
            )
            for m in self.measurements:
                metrics.update(m.metrics())
            write_json_atomic(self.run_dir / "metrics.json", metrics)
        if self.distributed:
            torch.distributed.barrier()
        return metrics
