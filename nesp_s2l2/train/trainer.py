"""Training loop: random ray batches → the model's loss → Adam, with an exponential or cosine
learning-rate schedule (optional warm-up), periodic evaluation, atomic checkpoints, resume, and
data-parallel training (torch.distributed; ``torchrun`` sets ``WORLD_SIZE``/``RANK``; gloo on
CPU, nccl on CUDA).

The loop owns no model policy: the loss is :meth:`PolarRadianceModel.loss` and the
occupancy-grid schedule :meth:`PolarRadianceModel.before_train_step`.

Spectral datasets (one channel per wavelength band): a band-as-channel model fits every
training band (``data.bands_nm``, default all) as a colour channel; a spectral model
(``model.spectral``) draws (ray, band) pairs — ``train.bands_per_ray`` distinct training bands
per ray — and is scored at ``eval.bands_nm`` (default: the training bands), with per-band
metrics under ``per_channel`` in metrics.json. Optional measurements
(the bare-MLP throughput probe) ride along as callbacks (:class:`TrainerCallback`).

Run folder layout::

    <run_dir>/config.yaml            resolved config
    <run_dir>/checkpoints/last.pt    model, optimizer, grid, step, RNG states, counters
    <run_dir>/metrics.json           final held-out metrics + timing
    <run_dir>/train_log.jsonl        one line per progress update / quick evaluation
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Protocol

import torch
from torch import nn
from tqdm import tqdm

from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.data.rays import split_rays
from nesp_s2l2.data.spectral import band_indices, select_bands
from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.eval.throughput import ThroughputProbe
from nesp_s2l2.eval.views import evaluate_views
from nesp_s2l2.io.atomic import write_json_atomic
from nesp_s2l2.model import PolarRadianceModel, adam, build_model
from nesp_s2l2.train.checkpoints import (
    checkpoint_path,
    load_checkpoint,
    save_checkpoint,
)
from nesp_s2l2.train.config import (
    ExperimentConfig,
    config_to_dict,
    save_config,
)
from nesp_s2l2.train.memory import keep_freed_memory

__all__ = [
    "Trainer",
    "TrainerCallback",
    "default_callbacks",
    "resolve_device",
    "lr_at",
    "model_of",
    "training_bands",
    "loss_fell",
]


def resolve_device(name: str) -> torch.device:
    """``auto`` → CUDA when available (the local rank's GPU under torchrun), else CPU."""
    if name == "auto":
        if torch.cuda.is_available():
            return torch.device("cuda", int(os.environ.get("LOCAL_RANK", 0)))
        return torch.device("cpu")
    dev = torch.device(name)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"train.device = {name!r}, but CUDA is not available")
    return dev


def model_of(
    config: ExperimentConfig,
    scene_bbox: torch.Tensor,
    channels: int,
    wavelengths_nm: list[float] | None = None,
) -> PolarRadianceModel:
    """The (untrained) model of an experiment config over a dataset's scene box (a spectral
    model: 1 channel and its training ``wavelengths_nm``)."""
    return build_model(config.model, config.sampler, scene_bbox, channels, wavelengths_nm)


def training_bands(config: ExperimentConfig, dataset: PolarDataset) -> list[float] | None:
    """The wavelengths (nm) a run trains on: ``data.bands_nm`` or all bands of a spectral
    dataset; None for a colour dataset. ValueError (naming the key) when ``model.spectral``
    needs a spectral dataset or a band is not in the dataset."""
    bands = dataset.wavelengths_nm
    if bands is None:
        if config.model.spectral or config.data.bands_nm is not None:
            key = "model.spectral" if config.model.spectral else "data.bands_nm"
            raise ValueError(
                f"{key}: needs a spectral dataset (one channel per wavelength band, named in "
                f"nm); {dataset.root} has channels {dataset.channels}"
            )
        return None
    if config.data.bands_nm is None:
        return list(bands)
    return [bands[i] for i in band_indices(bands, config.data.bands_nm, "data.bands_nm")]


def lr_at(config: ExperimentConfig, progress: float, step: int) -> float:
    """Learning rate at ``progress`` (share of the budget, 0 … 1) and optimizer ``step``:
    ``train.lr`` → ``train.lr_final`` along ``train.lr_schedule`` (exponential, or cosine),
    times a linear warm-up from 1/100 over the first ``train.lr_warmup_steps`` steps."""
    t = config.train
    p = min(max(progress, 0.0), 1.0)
    if t.lr_schedule == "cosine":
        lr = t.lr_final + (t.lr - t.lr_final) * 0.5 * (1.0 + math.cos(math.pi * p))
    else:
        lr = t.lr * (t.lr_final / t.lr) ** p
    if t.lr_warmup_steps > 0 and step < t.lr_warmup_steps:
        lr *= 0.01 + 0.99 * step / t.lr_warmup_steps
    return lr


class TrainerCallback(Protocol):
    """An optional measurement riding along training (e.g.
    :class:`nesp_s2l2.eval.throughput.ThroughputProbe`). ``name`` keys its checkpoint state."""

    name: str

    def on_step(self, trainer: Trainer, samples: int, seconds: float) -> None:
        """After each training step: network ``samples`` evaluated, the step's ``seconds``."""

    def metrics(self) -> dict:
        """Entries merged into ``metrics.json``."""

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


def default_callbacks(config: ExperimentConfig) -> list[TrainerCallback]:
    """The measurements a config asks for: the bare-MLP throughput probe every
    ``train.bare_mlp_every`` steps (off when 0)."""
    t = config.train
    if t.bare_mlp_every > 0:
        return [ThroughputProbe(t.bare_mlp_every)]
    return []


class Trainer:
    """Fit a :class:`PolarRadianceModel` to a dataset and write a run folder.

    Args:
        config: the experiment.
        run_dir: output folder.
        dataset: an already loaded dataset (default: :func:`prepare_dataset` of ``config.data``).
        resume: continue from ``<run_dir>/checkpoints/last.pt``.
        progress: show a tqdm progress bar.
        callbacks: measurements riding along (default: :func:`default_callbacks` of the
            config).
    """

    def __init__(
        self,
        config: ExperimentConfig,
        run_dir: str | os.PathLike,
        dataset: PolarDataset | None = None,
        resume: bool = False,
        progress: bool = True,
        callbacks: list[TrainerCallback] | None = None,
    ) -> None:
        self.config = config
        self.run_dir = Path(run_dir)
        self.world_size = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.device = resolve_device(config.train.device)
        if config.train.threads:
            torch.set_num_threads(config.train.threads)
        if self.device.type == "cpu":
            keep_freed_memory()  # CPU steps allocate MB-sized temporaries op after op
        self.distributed = self.world_size > 1
        if self.distributed and not torch.distributed.is_initialized():
            backend = "nccl" if self.device.type == "cuda" else "gloo"
            if self.device.type == "cuda":
                torch.cuda.set_device(self.device)
            torch.distributed.init_process_group(backend=backend)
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
        self.optimizer = adam(self.model.parameters(), config.train.lr)
        self.ddp: nn.Module | None = None
        if self.distributed:
            ids = [self.device.index] if self.device.type == "cuda" else None
            try:  # the grid buffers are updated identically on every rank: no per-step sync
                self.ddp = nn.parallel.DistributedDataParallel(
                    self.model, device_ids=ids, forward_sync_buffers=False
                )
            except TypeError:  # older torch
                self.ddp = nn.parallel.DistributedDataParallel(
                    self.model, device_ids=ids, broadcast_buffers=False
                )
        self.rays = split_rays(self.dataset, config.data.train_split).to(self.device)
        if self.rays.stokes is None:
            raise ValueError(f"split {config.data.train_split!r} has no images to train on")
        if self.rays.mask is not None and not bool(self.rays.mask.any()):
            raise ValueError(
                f"split {config.data.train_split!r}: every target entry is masked (not observed)"
            )
        self.weights = torch.tensor(config.train.loss_weights, device=self.device)
        if self.spectral:  # dataset channel of each training band, and its wavelength
            idx = band_indices(self.dataset.wavelengths_nm, self.train_wavelengths, "bands")
            self.band_channels = torch.tensor(idx, device=self.device)
            self.band_nm = torch.tensor(self.train_wavelengths, device=self.device)
        # Ray choice differs per rank; grid updates use the same seed everywhere.
        self.ray_gen = torch.Generator(device=self.device).manual_seed(
            config.train.seed * 1000 + self.rank + 1
        )
        self.grid_gen = torch.Generator(device=self.device).manual_seed(config.train.seed + 7)
        self.step = 0
        self.elapsed = 0.0  # training seconds so far (all sessions), evaluation excluded
        self.samples = 0  # network evaluations (this rank) so far
        self.rays_done = 0
        self.losses: list[float] = []
        self.callbacks = default_callbacks(config) if callbacks is None else list(callbacks)
        if resume:
            self._load(checkpoint_path(self.run_dir))
        if self.is_main:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            save_config(config, self.run_dir / "config.yaml")
            if not resume:  # a fresh run starts a fresh log
                (self.run_dir / "train_log.jsonl").unlink(missing_ok=True)

    # ---------------------------------------------------------------- checkpoints
    def _state(self) -> dict:
        return {
            "step": self.step,
            "elapsed": self.elapsed,
            "samples": self.samples,
            "rays_done": self.rays_done,
            "losses": self.losses,
            "callbacks": {cb.name: cb.state_dict() for cb in self.callbacks},
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "ray_gen": self.ray_gen.get_state(),
            "grid_gen": self.grid_gen.get_state(),
            "config": config_to_dict(self.config),
            "channels": self.channels,
            "wavelengths_nm": self.train_wavelengths if self.spectral else None,
            "scene_bbox": torch.as_tensor(self.dataset.scene_bbox).cpu(),
            "world_size": self.world_size,
        }

    def save(self) -> None:
        if self.is_main:
            save_checkpoint(checkpoint_path(self.run_dir), self._state())

    def _load(self, path: Path) -> None:
        state = load_checkpoint(path, map_location=self.device)
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.step = int(state["step"])
        self.elapsed = float(state["elapsed"])
        self.samples = int(state["samples"])
        self.rays_done = int(state["rays_done"])
        self.losses = list(state["losses"])
        saved = state.get("callbacks", {})
        for cb in self.callbacks:
            if cb.name in saved:
                cb.load_state_dict(saved[cb.name])
        # Generator states are CPU byte tensors for every device.
        if self.world_size == int(state.get("world_size", 1)):
            self.ray_gen.set_state(state["ray_gen"].cpu())
        self.grid_gen.set_state(state["grid_gen"].cpu())

    # ---------------------------------------------------------------- training
    def _log(self, record: dict) -> None:
        if self.is_main:
            with open(self.run_dir / "train_log.jsonl", "a") as fh:
                fh.write(json.dumps(record) + "\n")

    def _synced_seconds(self, seconds: float) -> float:
        """The step's duration, the same on every rank (the slowest rank's) under DDP.

        The lr schedule and the end of training follow ``elapsed`` when
        ``train.max_seconds`` is set; ranks with different clocks would otherwise get
        different learning rates or stop at different steps (and hang in all-reduce).
        """
        if not self.distributed:
            return seconds
        t = torch.tensor([seconds], dtype=torch.float64, device=self.device)
        torch.distributed.all_reduce(t, op=torch.distributed.ReduceOp.MAX)
        return float(t.item())

    def progress(self) -> float:
        """Share of the budget used: the further of steps and seconds."""
        p = self.step / self.config.train.steps
        if self.config.train.max_seconds:
            p = max(p, self.elapsed / self.config.train.max_seconds)
        return p

    def train_step(self) -> float:
        """One optimizer step on a random batch (this rank's share of ``train.batch_rays``);
        returns the loss. The caller runs the model's grid schedule first."""
        cfg = self.config
        batch = max(1, cfg.train.batch_rays // self.world_size)
        idx = torch.randint(len(self.rays), (batch,), generator=self.ray_gen, device=self.device)
        rays = self.rays.index(idx)
        net = self.ddp if self.ddp is not None else self.model
        target, mask, wavelengths = rays.stokes, rays.mask, None
        if self.spectral:  # (ray, band) pairs: bands_per_ray distinct training bands per ray
            k = len(self.train_wavelengths)
            m = min(cfg.train.bands_per_ray, k)
            pick = torch.rand(batch, k, generator=self.ray_gen, device=self.device)
            pick = pick.argsort(dim=-1)[:, :m]  # (B, m) indices into the training bands
            channel = self.band_channels[pick]
            target = target.gather(1, channel.unsqueeze(-1).expand(-1, -1, 4))
            if mask is not None:
                mask = mask.gather(1, channel.unsqueeze(-1).expand(-1, -1, 4))
            wavelengths = self.band_nm[pick]
        pred, stats = net(
            rays.origins, rays.directions, rays.camera_frames, True, self.ray_gen, wavelengths
        )
        loss = self.model.loss(pred, target, self.weights, mask)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        for group in self.optimizer.param_groups:
            group["lr"] = lr_at(cfg, self.progress(), self.step)
        self.optimizer.step()
        self.samples += stats["samples"]
        self.rays_done += batch
        return float(loss.detach())

    def eval_wavelengths(self) -> list[float] | None:
        """A spectral model's evaluation wavelengths (``eval.bands_nm`` or the training
        bands); None otherwise."""
        if not self.spectral:
            return None
        return list(self.config.eval.bands_nm or self.train_wavelengths)

    def eval_views(self) -> tuple[list, list[float] | None, list[str] | None]:
        """(views of the eval split, the wavelengths a spectral model renders them at, the
        channel names for per-band metrics) — the views hold just those bands."""
        cfg = self.config
        lam = self.eval_wavelengths()
        dataset = self.dataset
        if lam is not None:
            dataset = select_bands(dataset, lam, "eval.bands_nm")
        views = dataset.splits.get(cfg.data.eval_split) or []
        if cfg.eval.max_views:
            views = views[: cfg.eval.max_views]
        names = None if dataset.wavelengths_nm is None else dataset.channels
        return views, lam, names

    def quick_eval(self) -> dict | None:
        views, lam, _ = self.eval_views()
        if not views or not self.is_main:
            return None
        m = evaluate_views(
            self.model,
            views[:1],
            self.config.eval.chunk,
            self.config.eval.band_degrees,
            self.device,
            wavelengths_nm=lam,
            extrapolate=self.config.eval.extrapolate,
        )
        return {
            "step": self.step,
            "elapsed": self.elapsed,
            "s0_psnr": m["s0_psnr"],
            "stokes_psnr": m["stokes_psnr"],
        }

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
        window_t, window_rays, window_samples = time.perf_counter(), 0, 0
        try:
            while self.progress() < 1.0:
                t0 = time.perf_counter()
                self.model.before_train_step(self.step, self.grid_gen)
                samples_before = self.samples
                loss = self.train_step()
                self.step += 1
                step_seconds = self._synced_seconds(time.perf_counter() - t0)
                self.elapsed += step_seconds
                step_samples = self.samples - samples_before
                window_rays += cfg.train.batch_rays
                window_samples += step_samples
                for cb in self.callbacks:
                    cb.on_step(self, step_samples, step_seconds)
                last_step = self.progress() >= 1.0
                if self.step % cfg.train.log_every == 0 or self.step == 1 or last_step:
                    self.losses.append(loss)
                    dt = max(time.perf_counter() - window_t, 1e-9)
                    record = {
                        "step": self.step,
                        "loss": loss,
                        "rays_per_s": window_rays / dt,
                        "samples_per_ray": window_samples / max(window_rays / self.world_size, 1),
                        "occupied": self.model.grid.occupied_fraction if self.model.grid else 1.0,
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
                    window_t, window_rays, window_samples = time.perf_counter(), 0, 0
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
                    window_t = time.perf_counter()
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
        self.model.warming_up = False
        self.save()
        return self.finish()

    def finish(self) -> dict:
        """Evaluate on the eval split, add the callbacks' measurements, write
        ``metrics.json``."""
        cfg = self.config
        total_samples = self.samples * self.world_size
        metrics: dict = {}
        if self.is_main:
            views, lam, names = self.eval_views()
            if not views:
                raise ValueError(f"data.eval_split = {cfg.data.eval_split!r}: no views to evaluate")
            metrics = evaluate_views(
                self.model,
                views,
                cfg.eval.chunk,
                cfg.eval.band_degrees,
                self.device,
                wavelengths_nm=lam,
                extrapolate=cfg.eval.extrapolate,
                channel_names=names,
            )
            if self.train_wavelengths is not None:
                metrics["spectral"] = self.spectral
                metrics["train_wavelengths_nm"] = self.train_wavelengths
                metrics["eval_wavelengths_nm"] = lam or self.train_wavelengths
            metrics.update(
                {
                    "head": cfg.model.head,
                    "name": cfg.name,
                    "steps": self.step,
                    "train_seconds": self.elapsed,
                    "samples_per_second": total_samples / max(self.elapsed, 1e-9),
                    "rays_per_second": self.rays_done * self.world_size / max(self.elapsed, 1e-9),
                    "samples_per_ray": self.samples / max(self.rays_done, 1),
                    "world_size": self.world_size,
                    "eval_views": len(views),
                    "eval_split": cfg.data.eval_split,
                    "occupied_fraction": self.model.grid.occupied_fraction
                    if self.model.grid is not None
                    else 1.0,
                    "flops_per_sample": self.model.field.flops_per_sample(),
                    "parameters": sum(p.numel() for p in self.model.parameters()),
                    "first_loss": self.losses[0] if self.losses else None,
                    "final_loss": self.losses[-1] if self.losses else None,
                    "device": str(self.device),
                }
            )
            for cb in self.callbacks:
                metrics.update(cb.metrics())
            write_json_atomic(self.run_dir / "metrics.json", metrics)
        if self.distributed:
            torch.distributed.barrier()
        return metrics


def loss_fell(metrics: dict) -> bool:
    """True when the last logged training loss is below the first one."""
    return (metrics.get("final_loss") or math.inf) < (metrics.get("first_loss") or -math.inf)
