"""Experiment configuration: YAML → typed dataclasses, with ``key.sub=value`` overrides.

One dataclass per concern; each field's comment is the meaning of that YAML key. The model's
own sections (``model``, ``sampler``) are defined with the model, in
:mod:`nesp_s2l2.model.config`, and gathered here into :class:`ExperimentConfig`. Loading,
overrides and type checks are :mod:`nesp_s2l2.io.config` (OmegaConf structured configs):
unknown keys and bad values raise ``ValueError`` naming the key and the file (or
"<file> + command-line overrides"); range checks are :meth:`ExperimentConfig.validate`.
Relative ``data.root`` / ``data.generate`` paths are resolved against the current working
directory (run the tools from the repository root).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from typing import Any

from nesp_s2l2.data.config import DataConfig
from nesp_s2l2.data.dofp import PATTERNS
from nesp_s2l2.data.loaders import IMAGE_KEYS
from nesp_s2l2.data.spectral import check_wavelengths_nm
from nesp_s2l2.fields.heads import HEAD_NAMES
from nesp_s2l2.io.atomic import write_text_atomic
from nesp_s2l2.io.config import apply_dotlist, build, config_yaml, load
from nesp_s2l2.model.config import ModelConfig, SamplerConfig

__all__ = [
    "DataConfig",
    "ModelConfig",
    "SamplerConfig",
    "TrainConfig",
    "EvalConfig",
    "ExperimentConfig",
    "load_config",
    "apply_overrides",
    "config_to_dict",
    "save_config",
    "LR_SCHEDULES",
]

LR_SCHEDULES = ("exponential", "cosine")


@dataclass
class TrainConfig:
    steps: int = 3000  # optimizer steps (the lr schedule spans them)
    max_seconds: float | None = None  # wall-clock budget; the schedule follows whichever ends first
    batch_rays: int = 4096  # rays per step (all ranks together)
    lr: float = 5e-3  # initial Adam learning rate
    lr_final: float = 5e-4  # final learning rate
    lr_schedule: str = "exponential"  # lr → lr_final over the budget: exponential or cosine
    lr_warmup_steps: int = 0  # linear ramp from lr/100 to lr over the first steps (0: none)
    loss_weights: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0, 1.0])  # s0..s3
    seed: int = 0
    device: str = "auto"  # auto (CUDA when present), cpu, cuda, cuda:1, ...
    threads: int | None = None  # torch CPU threads (None: torch's default)
    eval_every: int = 500  # steps between quick evaluations on one view (0: never)
    checkpoint_every: int = 500  # steps between checkpoints (always one at the end)
    log_every: int = 20  # steps between progress-bar updates
    bare_mlp_every: int = 50  # steps between timings of a bare copy of the network (0: off)
    bare_mlp_seconds: float | None = None  # 0 also turns the bare-MLP timing off (older key)
    bands_per_ray: int = 1  # spectral models: training bands drawn per ray (distinct)


@dataclass
class EvalConfig:
    chunk: int = 16384  # rays rendered at once
    band_degrees: float = 2.0  # half-width of the singular band (degrees)
    max_views: int | None = None  # evaluate only the first views of the split
    # Spectral models: the dataset bands (nm) the metrics are computed at (None: the training
    # bands); per-band metrics go to metrics.json's per_channel.
    bands_nm: list[float] | None = None
    extrapolate: bool = False  # spectral models: allow wavelengths outside the trained range


@dataclass
class ExperimentConfig:
    name: str = "experiment"
    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)

    def validate(self, source: str = "config") -> None:
        """Range checks that types alone cannot express; ValueError names key and source."""

        def bad(key: str, value: Any, why: str) -> None:
            raise ValueError(f"{source}: {key} = {value!r}: {why}")

        for key in ("image_key", "eval_image_key"):
            value = getattr(self.data, key)
            if value is not None and value not in IMAGE_KEYS:
                bad(f"data.{key}", value, f"expected one of {', '.join(IMAGE_KEYS)}")
        if self.data.channels is not None and not self.data.channels:
            bad("data.channels", self.data.channels, "needs at least one channel (or null)")
        if self.data.sensor is not None and self.data.sensor not in PATTERNS:
            bad("data.sensor", self.data.sensor, f"expected one of {', '.join(PATTERNS)}")
        if self.model.head not in HEAD_NAMES:
            bad("model.head", self.model.head, f"expected one of {', '.join(HEAD_NAMES)}")
        for key in ("width", "depth", "view_width", "background_width"):
            if getattr(self.model, key) < 1:
                bad(f"model.{key}", getattr(self.model, key), "must be positive")
        if self.model.skip is not None and not 1 <= self.model.skip < self.model.depth:
            bad("model.skip", self.model.skip, f"must be in 1 .. depth-1 = {self.model.depth - 1}")
        for key, value in (
            ("data.bands_nm", self.data.bands_nm),
            ("eval.bands_nm", self.eval.bands_nm),
        ):
            if value is not None:
                if not value:
                    bad(key, value, "needs at least one band (or null)")
                try:
                    check_wavelengths_nm(value, key)
                except ValueError as exc:
                    raise ValueError(f"{source}: {exc}") from None
        if self.data.bands_nm is not None and self.data.channels is not None:
            bad(
                "data.bands_nm", self.data.bands_nm, "give data.channels or data.bands_nm, not both"
            )
        if self.model.spectral_trunk and not self.model.spectral:
            bad("model.spectral_trunk", True, "needs model.spectral: true")
        if self.eval.bands_nm is not None and not self.model.spectral:
            bad(
                "eval.bands_nm",
                self.eval.bands_nm,
                "needs model.spectral: true (a band-as-channel model renders its training bands)",
            )
        if self.model.wavelength_frequencies < 0:
            bad("model.wavelength_frequencies", self.model.wavelength_frequencies, "must be >= 0")
        if self.train.bands_per_ray < 1:
            bad("train.bands_per_ray", self.train.bands_per_ray, "must be positive")
        if self.sampler.num_samples < 1:
            bad("sampler.num_samples", self.sampler.num_samples, "must be positive")
        if self.train.steps < 1:
            bad("train.steps", self.train.steps, "must be positive")
        if self.train.batch_rays < 1:
            bad("train.batch_rays", self.train.batch_rays, "must be positive")
        if len(self.train.loss_weights) != 4:
            bad("train.loss_weights", self.train.loss_weights, "needs 4 weights (s0, s1, s2, s3)")
        if self.train.lr <= 0 or self.train.lr_final <= 0:
            bad("train.lr", (self.train.lr, self.train.lr_final), "learning rates must be > 0")
        if self.train.lr_schedule not in LR_SCHEDULES:
            bad("train.lr_schedule", self.train.lr_schedule, f"expected one of {LR_SCHEDULES}")
        if self.train.lr_warmup_steps < 0:
            bad("train.lr_warmup_steps", self.train.lr_warmup_steps, "must be >= 0")
        dev = self.train.device
        if not (dev in ("auto", "cpu", "cuda") or dev.startswith("cuda:")):
            bad("train.device", dev, "expected auto, cpu, cuda or cuda:N")


def config_to_dict(config: ExperimentConfig) -> dict:
    return dataclasses.asdict(config)


def config_from_dict(values: dict, source: str = "config") -> ExperimentConfig:
    """Check a config mapping (as read from YAML) against the schema, then :meth:`validate`."""
    config = build(ExperimentConfig, values, source)
    config.validate(source)
    return config


def apply_overrides(values: dict, overrides: list[str], source: str = "command line") -> dict:
    """Apply ``key.sub=value`` strings (values parsed as YAML) to a nested config dict.

    Unknown keys are caught when the result is built (:func:`config_from_dict`).
    """
    return apply_dotlist(values, overrides, source)


def load_config(path: str | os.PathLike, overrides: list[str] | None = None) -> ExperimentConfig:
    """Read an experiment YAML, apply overrides, validate; errors name the key and file."""
    return load(path, overrides, config_from_dict)


def save_config(config: ExperimentConfig, path: str | os.PathLike) -> None:
    """Write the resolved config as YAML, atomically."""
    write_text_atomic(path, config_yaml(config))
