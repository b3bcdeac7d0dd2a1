"""A spec expanded into points: head × scene × (grid product + extra points) × seed, each with
its ``key.sub=value`` overrides and a stable id."""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from typing import Any

from nesp_s2l2.experiments.sweep.spec import SweepSpec

__all__ = ["SweepPoint", "expand_points"]


@dataclass
class SweepPoint:
    """One trained configuration: ``scene``, ``head``, ``seed`` and grid ``values``."""

    scene: str
    head: str
    seed: int
    values: dict[str, Any]
    overrides: list[str]  # every override, in order: spec, scene, grid values, head, seed
    base_config: str = ""

    @property
    def point_id(self) -> str:
        """``<scene>-<head>-s<seed>-<hash>``; the hash covers the base config path and every
        override (edit the base config file itself and the old points still count)."""
        key = json.dumps({"base": self.base_config, "overrides": self.overrides}, sort_keys=True)
        digest = hashlib.sha1(key.encode()).hexdigest()[:8]
        return f"{self.scene}-{self.head}-s{self.seed}-{digest}"


def _override(key: str, value: Any) -> str:
    return f"{key}={json.dumps(value)}"  # JSON is YAML: nesp-train's override parser reads it


def expand_points(spec: SweepSpec) -> list[SweepPoint]:
    """Every head × scene × (grid product + extra points) × seed, scene-major then head."""
    keys = list(spec.grid)
    combos = [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*spec.grid.values())]
    if not spec.grid:  # no grid: the extra points only (or the base config alone)
        combos = [] if spec.points else [{}]
    # (values, heads or None, scenes or None); grid points apply to every head and scene.
    entries: list[tuple[dict, list | None, list | None]] = [(c, None, None) for c in combos]
    for p in spec.points:
        values = {k: v for k, v in p.items() if k not in ("heads", "scenes")}
        entries.append((values, p.get("heads"), p.get("scenes")))
    points: list[SweepPoint] = []
    seen: set[str] = set()
    for scene_name, scene in spec.scenes.items():
        for head in scene.heads or spec.heads:
            for values, only_heads, only_scenes in entries:
                if only_heads is not None and head not in only_heads:
                    continue
                if only_scenes is not None and scene_name not in only_scenes:
                    continue
                for seed in spec.seeds:
                    ov = list(spec.overrides) + list(scene.overrides)
                    ov += [_override(k, v) for k, v in sorted(values.items())]
                    ov += [_override("model.head", head), _override("train.seed", seed)]
                    point = SweepPoint(scene_name, head, seed, values, ov, spec.base_config)
                    if point.point_id not in seen:
                        seen.add(point.point_id)
                        points.append(point)
    return points
