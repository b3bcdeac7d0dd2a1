"""Experiment configuration: YAML → typed dataclasses, with ``key.sub=value`` overrides.

One dataclass per concern; each field's comment is the meaning of that YAML key. Unknown keys
raise ``ValueError`` naming the key and the file (or "command line" for overrides); values
are checked against the field types. Relative ``data.root`` / ``data.generate`` paths are
resolved against the current working directory (run the tools from the repository root).
"""

from __future__ import annotations

import dataclasses
import os
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from nesp_s2l2.fields.heads import HEAD_NAMES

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
class DataConfig:
    root: str = "data/singularity"  # dataset folder (transforms*.json + EXRs)
    generate: str | None = None  # nesp-datagen config that creates `root` when it is missing
    train_split: str = "train"  # split the model is fitted to
    eval_split: str = "test"  # split of the final metrics


@dataclass
class ModelConfig:
    head: str = "s2l2"  # polarimetric head: s2l2, duff, duff_linear, theta_phi
    pos_frequencies: int = 8  # positional-encoding frequencies L of position
    dir_frequencies: int = 4  # positional-encoding frequencies L of direction
    width: int = 64  # trunk hidden width
    depth: int = 4  # trunk hidden layers
    skip: int | None = 2  # trunk layer that sees the encoded position again (None: no skip)
    view_width: int = 64  # hidden width of the view-dependent branch
    density_bias: float = -3.0  # added to the raw density before softplus (start nearly empty)
    background: bool = True  # direction-only field for light from outside the box
    background_width: int = 64
    background_depth: int = 2
    background_frequencies: int = 4


@dataclass
class SamplerConfig:
    num_samples: int = 96  # stratified bins per ray across the scene box
    warmup_samples: int = 32  # bins per ray until the first occupancy update
    box_padding: float = 0.05  # the dataset's scene box grown by this share of its size
    occupancy: bool = True  # skip samples in empty cells of an occupancy grid
    grid_resolution: int = 48  # occupancy cells per axis
    grid_threshold: float = 0.01  # opacity of one step below which a cell counts as empty
    grid_decay: float = 0.95  # running-density decay per update
    grid_update_every: int = 16  # steps between occupancy updates
    grid_warmup: int = 128  # steps before the first update (all cells occupied until then)
    grid_update_fraction: float = 1.0  # share of cells refreshed per update
    early_stop_eps: float = 0.0  # skip samples the light reaching them is below (0: keep)
    alpha_threshold: float = 0.0  # skip samples of lower opacity (0: keep)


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


@dataclass
class EvalConfig:
    chunk: int = 16384  # rays rendered at once
    band_degrees: float = 2.0  # half-width of the singular band (degrees)
    max_views: int | None = None  # evaluate only the first views of the split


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

        if self.model.head not in HEAD_NAMES:
            bad("model.head", self.model.head, f"expected one of {', '.join(HEAD_NAMES)}")
        for key in ("width", "depth", "view_width", "background_width"):
            if getattr(self.model, key) < 1:
                bad(f"model.{key}", getattr(self.model, key), "must be positive")
        if self.model.skip is not None and not 1 <= self.model.skip < self.model.depth:
            bad("model.skip", self.model.skip, f"must be in 1 .. depth-1 = {self.model.depth - 1}")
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


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, key: str, source: str) -> Any:
    """Check/convert a YAML value to the annotated type ``tp``."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, key, source)
            except ValueError as exc:
                errors.append(str(exc))
        raise ValueError(errors[0] if errors else f"{source}: {key}: bad value {value!r}")
    if origin is list:
        (item,) = typing.get_args(tp)
        if not isinstance(value, list):
            raise ValueError(f"{source}: {key}: expected a list, got {value!r}")
        return [_coerce(v, item, f"{key}[{i}]", source) for i, v in enumerate(value)]
    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif tp is str:
        if isinstance(value, str):
            return value
    else:
        raise ValueError(f"{source}: {key}: unsupported field type {tp}")
    raise ValueError(f"{source}: {key}: expected {_type_name(tp)}, got {value!r}")


def _build(cls: type, values: Any, prefix: str, source: str) -> Any:
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise ValueError(f"{source}: {prefix or 'top level'}: expected a mapping, got {values!r}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    for key in values:
        if key not in names:
            full = f"{prefix}{key}"
            raise ValueError(
                f"{source}: unknown key {full!r} (known keys under "
                f"{prefix.rstrip('.') or 'the top level'}: {', '.join(sorted(names))})"
            )
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in values:
            continue
        tp = hints[f.name]
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(tp):
            kwargs[f.name] = _build(tp, values[f.name], f"{key}.", source)
        else:
            kwargs[f.name] = _coerce(values[f.name], tp, key, source)
    return cls(**kwargs)


def config_to_dict(config: ExperimentConfig) -> dict:
    return dataclasses.asdict(config)


def config_from_dict(values: dict, source: str = "config") -> ExperimentConfig:
    config = _build(ExperimentConfig, values, "", source)
    config.validate(source)
    return config


def apply_overrides(values: dict, overrides: list[str], source: str = "command line") -> dict:
    """Apply ``key.sub=value`` strings (values parsed as YAML) to a nested config dict.

    Unknown keys are caught when the result is built (:func:`config_from_dict`).
    """
    values = yaml.safe_load(yaml.safe_dump(values)) or {}
    for item in overrides:
        if "=" not in item:
            raise ValueError(f"{source}: override {item!r} is not of the form key.sub=value")
        key, raw = item.split("=", 1)
        parts = key.strip().split(".")
        if not all(parts):
            raise ValueError(f"{source}: override {item!r}: empty key component")
        node = values
        for p in parts[:-1]:
            child = node.setdefault(p, {})
            if not isinstance(child, dict):
                raise ValueError(f"{source}: override {item!r}: {p!r} is not a section")
            node = child
        node[parts[-1]] = yaml.safe_load(raw) if raw.strip() else None
    return values


def load_config(path: str | os.PathLike, overrides: list[str] | None = None) -> ExperimentConfig:
    """Read an experiment YAML, apply overrides, validate; errors name the key and file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {path}")
    with open(path) as fh:
        values = yaml.safe_load(fh) or {}
    if not isinstance(values, dict):
        raise ValueError(f"{path}: expected a mapping at the top level")
    config_from_dict(values, str(path))  # unknown keys of the file are blamed on the file
    if overrides:
        values = apply_overrides(values, overrides)
        return config_from_dict(values, f"{path} + command-line overrides")
    return config_from_dict(values, str(path))


def save_config(config: ExperimentConfig, path: str | os.PathLike) -> None:
    """Write the resolved config as YAML, atomically."""
    from nesp_s2l2.io.atomic import write_text_atomic

    write_text_atomic(path, yaml.safe_dump(config_to_dict(config), sort_keys=False))
