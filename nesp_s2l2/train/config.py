"""Experiment configuration: YAML → typed pydantic schemas, with ``key.sub=value`` overrides.

One schema per concern; each field's comment is the meaning of that YAML key, its type and
``Field`` constraints are its checks. The model's own sections (``model``, ``sampler``) are
defined with the model, in :mod:`nesp_s2l2.model.config`, the ``data`` section in
:mod:`nesp_s2l2.data.config`, and gathered here into :class:`ExperimentConfig`. Loading,
overrides and the one-line errors are :mod:`nesp_s2l2.io.config`: unknown keys and bad values
raise ``ValueError`` naming the file (or "<file> + command-line overrides"), the key and the
value. The defaults are the shipped default experiment, ``configs/experiments/demo.yaml``
(a test holds ``ExperimentConfig()`` equal to it but for the name and data paths).
Relative ``data.root`` / ``data.generate`` paths are resolved against the current working
directory (run the tools from the repository root).
"""

from __future__ import annotations

import os
from typing import Annotated, Literal

from pydantic import Field, model_validator

from nesp_s2l2.data.config import DataConfig, WavelengthsNm
from nesp_s2l2.io.atomic import write_text_atomic
from nesp_s2l2.io.config import Schema, build, config_problem, config_yaml, load
from nesp_s2l2.model.config import ModelConfig, SamplerConfig

__all__ = [
    "DataConfig",
    "ModelConfig",
    "SamplerConfig",
    "TrainConfig",
    "EvalConfig",
    "ExperimentConfig",
    "load_config",
    "config_from_dict",
    "config_to_dict",
    "save_config",
    "LR_SCHEDULES",
]

LR_SCHEDULES = ("exponential", "cosine")
BudgetShare = Annotated[float, Field(gt=0, lt=1)]  # a share of the training budget, in (0, 1)


class TrainConfig(Schema):
    steps: int = Field(4000, gt=0)  # optimizer steps (the lr schedule spans them)
    # Time budget (s on train.clock; None: none, the default: a run is then the same on every
    # machine); the schedule follows whichever of it and steps ends first
    max_seconds: float | None = Field(None, gt=0)
    # The step timer: wall clock, or this process's CPU time (time.process_time: a budget that
    # holds on a machine other jobs share; with threads: 1, as the threads' CPU time adds up)
    clock: Literal["wall", "process"] = "wall"
    batch_rays: int = Field(256, gt=0)  # rays per step (all ranks together)
    lr: float = Field(5e-3, gt=0)  # initial Adam learning rate
    lr_final: float = Field(5e-4, gt=0)  # final learning rate
    lr_schedule: Literal[LR_SCHEDULES] = "cosine"  # lr → lr_final over the budget
    lr_warmup_steps: int = Field(0, ge=0)  # linear ramp from lr/100 to lr (0: none)
    # Loss weights of s0, s1, s2, s3
    loss_weights: Annotated[list[float], Field(min_length=4, max_length=4)] = [1.0, 1.0, 1.0, 1.0]
    # Regularizers added to the loss (0: off). distortion_weight: mip-NeRF 360's distortion
    # loss of each ray's weights (their spread along the ray's s-axis, render/volume.py
    # distortion), mean over the rays: it gathers a fog into surfaces. plane_tv_weight:
    # K-Planes' total variation of the planes (model.encoding: planes only)
    distortion_weight: float = Field(0.0, ge=0)
    plane_tv_weight: float = Field(0.0, ge=0)
    # Coarse-to-fine: [[f, until], ...] trains on the views box-filtered over f x f pixel
    # blocks (one ray through each block's centre, data/rays.py DownscaledRays) until that
    # share of the budget (steps or seconds, whichever is further), then on the next stage;
    # factors descending (> 1), shares ascending in (0, 1); full resolution after the last.
    # []: full resolution throughout
    coarse_to_fine: list[tuple[Annotated[int, Field(gt=1)], BudgetShare]] = []
    # Error-driven rays: this share of each full-resolution batch is drawn from tiles of
    # error_tile x error_tile pixels with probability by their running loss (data/batches.py
    # ErrorTiles), the rest uniformly; the loss is not reweighted. 0: all uniform
    error_sampling: float = Field(0.0, ge=0, le=1)
    error_tile: int = Field(16, gt=0)
    seed: int = 0
    device: str = Field("auto", pattern=r"^(auto|cpu|cuda(:\d+)?)$")  # auto: CUDA when present
    threads: int | None = Field(None, gt=0)  # torch CPU threads (None: torch's default)
    eval_every: int = Field(0, ge=0)  # steps between quick evaluations on one view (0: never)
    checkpoint_every: int = Field(250, ge=0)  # steps between checkpoints (always one at the end)
    log_every: int = Field(20, gt=0)  # steps between progress-bar updates
    bare_mlp_every: int = Field(50, ge=0)  # steps between timings of a bare network copy (0: off)
    bands_per_ray: int = Field(1, gt=0)  # spectral models: training bands drawn per ray
    # Training times (s) at which the model is saved to <run_dir>/snapshots/ (quality-vs-time
    # curves, nesp_s2l2.experiments.time_to_quality); ascending
    snapshot_seconds: list[Annotated[float, Field(gt=0)]] = []
    # Optimizer steps after which the model is saved to <run_dir>/snapshots/ (quality-vs-steps
    # curves of a step budget, nesp_s2l2.experiments.seam_steps); ascending
    snapshot_steps: list[Annotated[int, Field(gt=0)]] = []

    @model_validator(mode="after")
    def _coarse_to_fine_descends(self) -> TrainConfig:
        stages = self.coarse_to_fine
        for (f0, u0), (f1, u1) in zip(stages, stages[1:], strict=False):
            if not (f1 < f0 and u1 > u0):
                why = (
                    f"stages must have descending factors and ascending shares, got "
                    f"{[list(s) for s in stages]}"
                )
                raise config_problem("coarse_to_fine", why)
        return self

    @model_validator(mode="after")
    def _snapshots_ascend(self) -> TrainConfig:
        s = self.snapshot_seconds
        if any(b <= a for a, b in zip(s, s[1:], strict=False)):
            raise config_problem("snapshot_seconds", f"must be strictly ascending, got {s}")
        k = self.snapshot_steps
        if any(b <= a for a, b in zip(k, k[1:], strict=False)):
            raise config_problem("snapshot_steps", f"must be strictly ascending, got {k}")
        return self


class EvalConfig(Schema):
    chunk: int = Field(16384, gt=0)  # rays rendered at once
    band_degrees: float = Field(2.0, gt=0)  # half-width of the singular band (degrees)
    max_views: int | None = Field(None, gt=0)  # evaluate only the first views of the split
    # Spectral models: the dataset bands (nm) the metrics are computed at (None: the training
    # bands); per-band metrics go to metrics.json's per_channel.
    bands_nm: WavelengthsNm | None = None
    extrapolate: bool = False  # spectral models: allow wavelengths outside the trained range


class ExperimentConfig(Schema):
    name: str = "experiment"
    data: DataConfig = DataConfig()
    model: ModelConfig = ModelConfig()
    sampler: SamplerConfig = SamplerConfig()
    train: TrainConfig = TrainConfig()
    eval: EvalConfig = EvalConfig()

    @model_validator(mode="after")
    def _plane_tv_needs_planes(self) -> ExperimentConfig:
        if self.train.plane_tv_weight > 0 and self.model.encoding != "planes":
            why = (
                f"{self.train.plane_tv_weight} needs model.encoding: planes (the positional "
                f"encoding, here {self.model.encoding!r}, has no planes)"
            )
            raise config_problem("train.plane_tv_weight", why)
        return self

    @model_validator(mode="after")
    def _bands_need_a_spectral_model(self) -> ExperimentConfig:
        if self.eval.bands_nm is not None and not self.model.spectral:
            why = "needs model.spectral: true (a band-as-channel model renders its training bands)"
            raise config_problem("eval.bands_nm", why)
        return self


def config_to_dict(config: ExperimentConfig) -> dict:
    """The config as plain data (the YAML form, :func:`config_from_dict` reads it back)."""
    return config.model_dump(mode="json")


def config_from_dict(values: dict, source: str = "config") -> ExperimentConfig:
    """Check a config mapping (as read from YAML) against the schema; errors name the key."""
    return build(ExperimentConfig, values, source)


def load_config(path: str | os.PathLike, overrides: list[str] | None = None) -> ExperimentConfig:
    """Read an experiment YAML, apply overrides, validate; errors name the key and file."""
    return load(path, overrides, config_from_dict)


def save_config(config: ExperimentConfig, path: str | os.PathLike) -> None:
    """Write the resolved config as YAML, atomically."""
    write_text_atomic(path, config_yaml(config))
