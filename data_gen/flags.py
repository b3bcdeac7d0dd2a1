"""nesp-datagen's convenience flags as config overrides (``--views``, ``--res``, ``--spp``,
``--seed``, ``--variant``, ``--world-pose``) and its ``--shard K/N`` value."""

from __future__ import annotations

import json
import math
from typing import Any

from data_gen.config import DatasetConfig, with_overrides

__all__ = ["flag_overrides", "apply_flags", "parse_shard"]


def flag_overrides(
    cfg: DatasetConfig,
    *,
    views: int | None = None,
    res: int | None = None,
    spp: int | None = None,
    seed: int | None = None,
    variant: str | None = None,
    world_pose: list[float] | None = None,
) -> list[str]:
    """The ``key.sub=value`` overrides that nesp-datagen's convenience flags stand for.

    ``views`` is the number of TRAIN views, spread over the train camera groups in
    proportion to their counts (at least one each; explicit azimuth lists are replaced by
    even spacing from the group's offset; with fewer views than train groups the last
    groups are dropped): one ``cameras.groups=[...]`` override. ``res`` sets
    ``render.width``; ``render.height`` keeps the config's aspect ratio. ``spp``, ``seed``,
    ``variant`` set ``render.*``; ``world_pose`` sets ``world_pose.euler_xyz_deg`` (degrees).
    """
    out: list[str] = []
    if views is not None:
        if views < 1:
            raise ValueError(f"--views: need at least 1 train view, got {views}")
        groups = [g for g in cfg.cameras.groups if g.split == "train"]
        if not groups:
            raise ValueError(f"{cfg.source}: --views given but the config has no train cameras")
        groups = groups[:views]
        total = sum(g.count for g in groups)
        counts = [max(1, math.floor(views * g.count / total)) for g in groups]
        order = sorted(range(len(groups)), key=lambda i: -groups[i].count)
        i = 0
        while sum(counts) < views:
            counts[order[i % len(order)]] += 1
            i += 1
        while sum(counts) > views:
            j = max(range(len(counts)), key=lambda k: counts[k])
            counts[j] -= 1
        new = {
            id(g): {"count": n, "azimuths_deg": None} for g, n in zip(groups, counts, strict=True)
        }
        kept = [  # identity: two groups may be equal configs
            {**g.model_dump(), **new.get(id(g), {})}
            for g in cfg.cameras.groups
            if g.split != "train" or id(g) in new
        ]
        out.append(f"cameras.groups={json.dumps(kept)}")
    if res is not None:
        if res < 1:
            raise ValueError(f"--res: width must be positive, got {res}")
        h = cfg.render.height or cfg.render.width
        out += [f"render.width={res}", f"render.height={max(1, round(res * h / cfg.render.width))}"]
    if spp is not None:
        if spp < 1:
            raise ValueError(f"--spp: must be positive, got {spp}")
        out.append(f"render.spp={spp}")
    if seed is not None:
        out.append(f"render.seed={seed}")
    if variant is not None:
        out.append(f"render.variant={json.dumps(variant)}")
    if world_pose is not None:
        if len(world_pose) != 3:
            raise ValueError(f"--world-pose: need 3 Euler angles in degrees, got {world_pose}")
        out.append(f"world_pose.euler_xyz_deg={json.dumps([float(a) for a in world_pose])}")
    return out


def apply_flags(cfg: DatasetConfig, **flags: Any) -> DatasetConfig:
    """A copy of ``cfg`` with nesp-datagen's convenience flags applied (:func:`flag_overrides`:
    ``views``, ``res``, ``spp``, ``seed``, ``variant``, ``world_pose``)."""
    return with_overrides(cfg, flag_overrides(cfg, **flags))


def parse_shard(text: str) -> tuple[int, int]:
    """``"K/N"`` → (k, n) with 0 <= k < n; ``ValueError`` naming the bad value otherwise."""
    try:
        k_text, n_text = text.split("/")
        k, n = int(k_text), int(n_text)
    except ValueError:
        raise ValueError(f"--shard: expected K/N (e.g. 0/2), got {text!r}") from None
    if n < 1 or not 0 <= k < n:
        raise ValueError(f"--shard: need 0 <= K < N, got {text!r}")
    return k, n
