"""The sweep spec schema (``configs/sweeps/<name>.yaml``; its keys are listed in
:mod:`nesp_s2l2.experiments.sweep`) and the columns of ``results.csv``."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from nesp_s2l2.fields.heads import HEAD_NAMES
from nesp_s2l2.io.config import NOT_A_KEY, ConfigError, build, load

__all__ = [
    "SCENE_SOURCES",
    "SceneSpec",
    "SweepSpec",
    "RESULT_COLUMNS",
    "parse_sweep_spec",
    "load_sweep_spec",
]


SCENE_SOURCES = ("dataset", "analytic")


@dataclass
class SceneSpec:
    source: str = "dataset"  # dataset: config.data (generated if missing); analytic: synthetic
    overrides: list[str] = field(default_factory=list)  # experiment overrides for this scene
    size: int = 32  # analytic scene: image size (pixels) of its views
    heads: list[str] | None = None  # heads trained on this scene (default: the spec's heads)


@dataclass
class SweepSpec:
    name: str = "sweep"
    base_config: str = "configs/experiments/demo.yaml"
    heads: list[str] = field(default_factory=lambda: ["s2l2", "duff"])
    overrides: list[str] = field(default_factory=list)
    scenes: dict[str, SceneSpec] = field(default_factory=lambda: {"default": SceneSpec()})
    grid: dict[str, list[Any]] = field(default_factory=dict)
    points: list[dict[str, Any]] = field(default_factory=list)
    seeds: list[int] = field(default_factory=lambda: [0])
    flops_rays: int = 1024
    select_head: str = "s2l2"
    select_tolerance_db: float = 0.2
    source: str = field(default="<dict>", metadata=NOT_A_KEY)  # where the spec was read from

    def validate(self) -> None:
        """Checks that the field types cannot express; errors name the key and the source."""

        def bad(key: str, why: str) -> ValueError:
            return ConfigError(f"{self.source}: {key}: {why}")

        if not self.name:
            raise bad("name", "expected a non-empty string")
        if not self.heads:
            raise bad("heads", "at least one head is needed")
        for i, h in enumerate(self.heads):
            if h not in HEAD_NAMES:
                raise bad(f"heads[{i}]", f"{h!r}: expected one of {', '.join(HEAD_NAMES)}")
        if len(set(self.heads)) != len(self.heads):
            raise bad("heads", f"duplicates in {self.heads}")
        if not self.scenes:
            raise bad("scenes", "expected a non-empty mapping")
        for name, scene in self.scenes.items():
            if scene.source not in SCENE_SOURCES:
                raise bad(
                    f"scenes.{name}.source",
                    f"{scene.source!r}: expected one of {', '.join(SCENE_SOURCES)}",
                )
            for h in scene.heads or []:
                if h not in self.heads:
                    raise bad(f"scenes.{name}.heads", f"{h!r} is not in heads")
            if scene.size < 4:
                raise bad(f"scenes.{name}.size", f"expected an int >= 4, got {scene.size}")
        for key, values in self.grid.items():
            if not values:
                raise bad(f"grid.{key}", "expected a non-empty list")
            if key in ("model.head", "train.seed"):
                raise bad(f"grid.{key}", "use the 'heads' / 'seeds' keys instead")
        for i, point in enumerate(self.points):
            for key in ("heads", "scenes"):
                names = point.get(key, [])
                if not (isinstance(names, list) and all(isinstance(v, str) for v in names)):
                    raise bad(f"points[{i}].{key}", "expected a list of names")
        if not self.seeds:
            raise bad("seeds", "at least one seed is needed")
        if self.flops_rays < 1:
            raise bad("flops_rays", f"expected a positive int, got {self.flops_rays}")
        if self.select_head not in self.heads:
            raise bad("select_head", f"{self.select_head!r}: not among heads {self.heads}")
        if self.select_tolerance_db < 0:
            raise bad("select_tolerance_db", f"expected >= 0, got {self.select_tolerance_db}")


# Columns of results.csv, in order. Config values first, then measurements.
RESULT_COLUMNS = [
    "point_id",
    "scene",
    "head",
    "seed",
    "width",
    "depth",
    "pos_frequencies",
    "dir_frequencies",
    "view_width",
    "num_samples",
    "batch_rays",
    "steps",
    "max_seconds",
    "steps_done",
    "train_seconds",
    "flops_per_ray",
    "forward_flops_per_ray",
    "flops_per_sample",
    "samples_per_ray",
    "train_flops",
    "samples_per_second",
    "rays_per_second",
    "parameters",
    "s0_psnr",
    "stokes_psnr",
    "s1_rmse",
    "s2_rmse",
    "s3_rmse",
    "band_rmse",
    "outside_rmse",
    "jump_score",
    "jump_excess",
    "gt_jump_score",
    "overrides",
]


def parse_sweep_spec(values: Any, source: str = "<dict>") -> SweepSpec:
    """Validate a spec mapping into a :class:`SweepSpec` (errors name the key and source)."""
    spec = build(SweepSpec, values, source)
    spec.source = source
    spec.validate()
    return spec


def load_sweep_spec(path: str | os.PathLike) -> SweepSpec:
    """Read and validate a sweep spec YAML."""
    return load(path, None, parse_sweep_spec)
