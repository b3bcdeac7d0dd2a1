"""A dataset in a turned world: the config key ``data.world`` (:func:`world_rotation`,
:func:`rotate_world`, applied by :func:`nesp_s2l2.data.prepare.prepare_dataset` right after the
folder is read).

- ``as_read``: the world the reader gives (the default; nothing changes, the same object);
- ``level``: turned about the origin so that the cameras' mean up vector (the OpenGL +y column
  of every view's camera-to-world, all splits, :func:`nesp_s2l2.data.poses.mean_up`) becomes
  +z, by the smallest rotation doing so (:func:`nesp_s2l2.data.poses.rotation_between`). No
  translation, no scale. The Duff frame's singular plane (world z = 0 directions) is then the
  horizontal plane of a capture whose world up was, say, −y;
- ``random:<seed>``: turned by one rotation uniform on SO(3),
  ``nesp_s2l2.rotations.random_rotations(1, seed=<seed>, include_identity=False)[0]``: the
  world-invariance check (frame-free heads score the same in every world, frame-based ones
  need not).

Turning the world by ``R`` (:func:`rotate_world`): each camera-to-world ``[C | c]`` becomes
``[R C | R c]``, so every ray's origin and direction, and its Mitsuba camera frame, turn by ``R``;
the Stokes images (in those camera frames), masks and intrinsics are unchanged. The scene box
becomes the axis-aligned box of its 8 turned corners (larger unless ``R`` permutes axes), or,
when ``meta["scene_ball"]`` (``{"centre", "radius"}``, e.g. IDR's unit sphere, which the
``angles`` reader's box [−1, 1]³ stands for) says the box bounds a ball, the box of the turned
ball: the same cube for a ball about the origin, so the sampler's box and contraction are those
of the unturned world and only the frames turn (the world-invariance check then compares like
with like). World-space entries of ``meta`` follow: ``world_from_format`` (reader's world → the
files' world) becomes ``world_from_format · R⁻¹``, ``scene_bbox`` the turned box,
``camera_target`` (a point) and ``world_up`` (a vector) ``R ·`` themselves. Provenance records
of how the files' world was made are left as they are: nesp-datagen's ``world_pose`` and the
capture pipeline's ``world`` (``from_sfm``); ``meta["world_rotation"]`` (``(3, 3)`` list, the
rotation from the files' world to this one, composed when turned twice) and
``meta["world_setting"]`` (the ``data.world`` string) say which world a run used.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import numpy as np
import torch

from nesp_s2l2.data.poses import mean_up, rotation_between
from nesp_s2l2.data.types import PolarDataset, View
from nesp_s2l2.rotations import random_rotations

__all__ = [
    "AS_READ",
    "WORLD_CHOICES",
    "check_world",
    "world_rotation",
    "rotated_box",
    "rotate_world",
    "apply_world",
]

AS_READ = "as_read"
WORLD_CHOICES = (AS_READ, "level", "random:<seed>")
_RANDOM = re.compile(r"random:(\d+)")
_Z = np.array([0.0, 0.0, 1.0])


def check_world(world: str) -> str:
    """``world`` when it is a ``data.world`` setting (module docstring), else a one-line
    ValueError naming it."""
    seed = _RANDOM.fullmatch(str(world))
    if world in (AS_READ, "level") or (seed is not None and int(seed.group(1)) < 2**63):
        return world
    raise ValueError(
        f"unknown world {world!r}: give as_read, level or random:<seed> (<seed> a "
        "non-negative integer, e.g. random:3)"
    )


def world_rotation(dataset: PolarDataset, world: str) -> torch.Tensor | None:
    """The ``(3, 3)`` float64 rotation that ``world`` turns ``dataset``'s world by, or None
    for ``as_read``; ``level`` reads the cameras of every split."""
    check_world(world)
    if world == AS_READ:
        return None
    if world == "level":
        c2ws = [torch.as_tensor(v.c2w, dtype=torch.float64).cpu().numpy() for v in _views(dataset)]
        if not c2ws:
            raise ValueError(f"data.world = 'level': the dataset at {dataset.root} has no views")
        up = mean_up(np.stack(c2ws), "data.world = 'level'", "give data.world: as_read")
        return torch.from_numpy(rotation_between(up, _Z))
    seed = int(_RANDOM.fullmatch(world).group(1))
    return random_rotations(1, seed=seed, include_identity=False)[0]


def rotated_box(box: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """``(2, 3)`` [[min], [max]] axis-aligned box of the 8 corners of ``box`` ``(2, 3)``
    turned by ``rotation`` ``(3, 3)`` (computed in float64, returned in ``box``'s dtype)."""
    box = torch.as_tensor(box)
    b = box.to(torch.float64)
    corners = torch.stack(
        [torch.stack((b[i, 0], b[j, 1], b[k, 2])) for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    )  # (8, 3)
    turned = corners @ rotation.to(device=b.device, dtype=torch.float64).T
    return torch.stack((turned.min(0).values, turned.max(0).values)).to(box.dtype)


def _views(dataset: PolarDataset) -> list[View]:
    return [v for views in dataset.splits.values() for v in views]


def _rotated_view(view: View, rotation: torch.Tensor) -> View:
    """``view`` with its camera-to-world ``[C | c]`` → ``[R C | R c]`` (float64 products,
    the view's dtype and device kept); image, masks and intrinsics shared."""
    c2w = torch.as_tensor(view.c2w)
    m = c2w.to(torch.float64).clone()
    r = rotation.to(device=m.device, dtype=torch.float64)
    m[:3, :3] = r @ m[:3, :3]
    m[:3, 3] = r @ m[:3, 3]
    return dataclasses.replace(view, c2w=m.to(c2w.dtype))


def _turned_box(
    box: torch.Tensor, rotation: torch.Tensor, ball: dict[str, Any] | None
) -> torch.Tensor:
    """``(2, 3)`` scene box in the turned world (in ``box``'s dtype): the box of the turned
    ball when the box stands for one (``ball``: the turned ``meta["scene_ball"]``, module
    docstring), else the box of ``box``'s turned corners (:func:`rotated_box`)."""
    box = torch.as_tensor(box)
    if ball is None:
        return rotated_box(box, rotation)
    centre = torch.tensor(ball["centre"], dtype=torch.float64)
    radius = float(ball["radius"])
    return torch.stack((centre - radius, centre + radius)).to(box.dtype)


def _rotated_meta(meta: dict[str, Any], rotation: torch.Tensor, world: str) -> dict[str, Any]:
    """A copy of ``meta`` with its world-space entries turned (module docstring)."""
    r = rotation.to(torch.float64).cpu().numpy()
    out = dict(meta)
    if "world_from_format" in meta:
        inverse = np.eye(4)
        inverse[:3, :3] = r.T
        out["world_from_format"] = (np.asarray(meta["world_from_format"]) @ inverse).tolist()
    for key in ("camera_target", "world_up"):
        if key in meta:
            out[key] = (r @ np.asarray(meta[key], np.float64)).tolist()
    if "scene_ball" in meta:
        ball = meta["scene_ball"]
        out["scene_ball"] = {
            "centre": (r @ np.asarray(ball["centre"], np.float64)).tolist(),
            "radius": float(ball["radius"]),
        }
    if "scene_bbox" in meta:
        box = torch.as_tensor(np.asarray(meta["scene_bbox"], np.float64))
        out["scene_bbox"] = _turned_box(box, rotation, out.get("scene_ball")).tolist()
    before = np.asarray(meta.get("world_rotation", np.eye(3)), np.float64)
    out["world_rotation"] = (r @ before).tolist()
    out["world_setting"] = world
    return out


def rotate_world(
    dataset: PolarDataset, rotation: torch.Tensor, world: str = "rotation"
) -> PolarDataset:
    """``dataset`` in the world turned about the origin by ``rotation`` ``(3, 3)`` (a proper
    rotation; module docstring): a new dataset with new views (images, masks shared) and a new
    ``meta`` (``world`` is recorded as its ``world_setting``); ``dataset`` is left as it is."""
    rotation = torch.as_tensor(rotation, dtype=torch.float64)
    if tuple(rotation.shape) != (3, 3):
        raise ValueError(f"rotate_world: rotation must be (3, 3), got {tuple(rotation.shape)}")
    splits = {
        split: [_rotated_view(v, rotation) for v in views]
        for split, views in dataset.splits.items()
    }
    meta = _rotated_meta(dataset.meta, rotation, world)
    box = _turned_box(dataset.scene_bbox, rotation, meta.get("scene_ball"))
    return dataclasses.replace(dataset, splits=splits, scene_bbox=box, meta=meta)


def apply_world(dataset: PolarDataset, world: str) -> PolarDataset:
    """``dataset`` in the world ``world`` names (``data.world``): ``dataset`` itself for
    ``as_read``, else :func:`rotate_world` by :func:`world_rotation`."""
    rotation = world_rotation(dataset, world)
    return dataset if rotation is None else rotate_world(dataset, rotation, world)
