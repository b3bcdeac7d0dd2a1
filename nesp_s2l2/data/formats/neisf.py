"""NeISF's layout (Li et al., CVPR 2024; github.com/sony/NeISF) → :class:`PolarDataset`.

Follows ``mymodules/datasets.py``, ``NeISFDataset.load_data``::

    <root>/poses_bounds.npy            LLFF, N x 17 (:mod:`nesp_s2l2.data.formats.llff`)
    <root>/images_s0/img_001.exr ...   RGB float EXR, one per Stokes component s0, s1, s2
    <root>/images_s1/ , images_s2/
    <root>/masks/img_001.png           16-bit, 3 channels; valid where value / 65535 > 0.999

Conventions, as that code and its README state them:

- **Stokes scale**: s0 = (i000 + i045 + i090 + i135) / 2, s1 = i000 − i090, s2 = i045 − i135
  (README "Polarized images"): s0 is the total intensity, the scale of Mitsuba's ``stokes``
  integrator and of ours. Read as stored, no factor.
- **Stokes frame**: the camera frame of each pixel with x ⟂ the camera's up axis:
  ``polarutils.calc_diffuse_stokes_mitsuba`` builds its target basis as
  ``cross(wo, camera_y)`` ("confirmed to produce the same value as Mitsuba"), i.e. Mitsuba's
  camera frame (x = image right, y = image up, AoLP = ``atan2(s2, s1) / 2`` from x towards y,
  ``calc_aolp_from_s1s2``). So the images are our camera-frame Stokes as they are. NeISF has
  no world-referenced Stokes frame: every ray carries its camera's ``w2c``.
- **s3**: not stored; returned as 0 and masked (not observed).
- **Cameras**: LLFF [down, right, back] → [right, up, back] (``load_data``'s
  ``np.concatenate([poses[..., 1:2], -poses[..., :1], poses[..., 2:4]], -1)``); one (H, W, f)
  for all views (``renderutils.get_hwf_from_poses_bounds``); principal point (W/2, H/2).
  NeISF's README calls the 3 × 3 block a "world-to-camera matrix (R)", but its loader uses it
  as camera-to-world (it rotates camera rays into the world with it and takes column 3 as the
  ray origin); we follow the loader.
- **Pixel centres**: ``renderutils.generate_rays_cam_coord`` traces pixel (row j, col i)
  through ``(i − W/2, j − H/2)``, i.e. integer pixel corners; we use the centres
  (i + 0.5, j + 0.5) of :class:`~nesp_s2l2.data.types.Intrinsics` (COLMAP / OpenCV), half a
  pixel from NeISF's rays.
- **World**: NeISF requires every camera within radius 3 · 1.1 of the origin
  (``BOUNDING_SPHERE_R = 3``, ``preprocess_camera_normalization.py``); we read the world as
  stored, whatever its scale, and put the box at NeISF's bounding sphere when nothing else says
  where the scene is.

A ``nesp_export.json`` written by ``nesp-export``
(:func:`nesp_s2l2.data.formats.common.write_export_record`) restores our splits and scene box
and records the factor the writer scaled the world by (``world_scale``); without it every 8th
view is a test view (:func:`~nesp_s2l2.data.formats.common.assign_splits`). With
``normalize=False`` the reader undoes that factor: the world is the one the dataset was
exported from (docs/formats.md, "Training on other layouts").
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.data.formats.common import (
    Reader,
    ReaderOptions,
    make_dataset,
    read_export_record,
)
from nesp_s2l2.data.formats.llff import POSES_BOUNDS, read_poses_bounds
from nesp_s2l2.data.training_set import view_in_channels
from nesp_s2l2.data.types import Intrinsics, PolarDataset, View
from nesp_s2l2.io.exr import read_exr_channels

__all__ = ["detect", "read", "IMAGE_DIRS", "BOUNDING_SPHERE_R", "MASK_THRESHOLD"]

IMAGE_DIRS = ("images_s0", "images_s1", "images_s2")
BOUNDING_SPHERE_R = 3.0  # mymodules/globals.py
MASK_THRESHOLD = 0.999  # datasets.py: mask_img / MAX_16BIT > 0.999
_RGB = ("R", "G", "B")


def detect(root: Path) -> bool:
    """True when ``root`` holds NeISF's ``poses_bounds.npy`` and ``images_s0/``."""
    root = Path(root)
    return (root / POSES_BOUNDS).is_file() and (root / IMAGE_DIRS[0]).is_dir()


def image_name(index: int) -> str:
    """NeISF's file stem of the ``index``-th (0-based) view: ``img_001`` for 0."""
    return f"img_{index + 1:03d}"


def _read_rgb(path: Path, height: int, width: int, source: str) -> np.ndarray:
    channels = read_exr_channels(path)
    missing = [c for c in _RGB if c not in channels]
    if missing:
        raise ValueError(
            f"{path}: missing channels {missing} (NeISF stores RGB), found {sorted(channels)}"
        )
    image = np.stack([channels[c] for c in _RGB], axis=-1)
    if image.shape[:2] != (height, width):
        raise ValueError(
            f"{path}: image is {image.shape[1]}x{image.shape[0]} pixels, {source} says "
            f"width {width}, height {height}"
        )
    return image


def _read_mask(path: Path, height: int, width: int) -> np.ndarray:
    """``(H, W, 3)`` bool: NeISF's valid pixels (value / dtype max > 0.999)."""
    import imageio.v3 as iio

    raw = np.asarray(iio.imread(path))
    if raw.ndim == 2:
        raw = np.repeat(raw[:, :, None], 3, axis=2)
    if raw.shape[:2] != (height, width) or raw.shape[2] < 3:
        raise ValueError(
            f"{path}: mask is {raw.shape[1]}x{raw.shape[0]}x{raw.shape[2]}, its images "
            f"{width}x{height}x3"
        )
    scale = float(np.iinfo(raw.dtype).max) if raw.dtype.kind in "ui" else 1.0
    return raw[:, :, :3] / scale > MASK_THRESHOLD


def read(
    root: Path,
    *,
    channels: list[str] | None = None,
    load_images: bool = True,
    scene_bbox: Any = None,
    dtype: torch.dtype = torch.float32,
    normalize: bool = True,
) -> PolarDataset:
    """Read a NeISF dataset folder (module docstring).

    Args:
        root: the folder holding ``poses_bounds.npy`` and ``images_s0/ _s1/ _s2/``.
        channels: R, G, B (default), a subset, or ``["mono"]``
            (:func:`nesp_s2l2.data.training_set.view_in_channels`).
        load_images: read the images (False: cameras only).
        scene_bbox: ``(2, 3)`` world box of the content; default the export record's, else NeISF's
            bounding sphere (radius 3 about the origin).
        dtype: dtype of the Stokes images.
        normalize: True: the world as stored (NeISF's, all cameras within its bounding
            sphere). False: the world of the dataset it was exported from, the stored one
            divided by the export record's ``world_scale`` (1 without a record).
    """
    root = Path(root)
    poses = read_poses_bounds(root / POSES_BOUNDS)
    n = len(poses)
    hwf0 = poses.hwf[0]
    differ = np.nonzero((poses.hwf != hwf0).any(axis=1))[0]
    if len(differ):
        i = int(differ[0])
        raise ValueError(
            f"{root / POSES_BOUNDS}: row {i}: hwf {poses.hwf[i].tolist()} differs from row 0 "
            f"{hwf0.tolist()} (NeISF needs one height, width and focal for all views)"
        )
    height, width, focal = int(hwf0[0]), int(hwf0[1]), float(hwf0[2])
    for folder in IMAGE_DIRS:
        found = sorted((root / folder).glob("*.exr")) if (root / folder).is_dir() else []
        if len(found) != n:
            raise ValueError(
                f"{root / folder}: {len(found)} EXR images, but {POSES_BOUNDS} has {n} poses"
            )
    record = read_export_record(root, "neisf") or {}
    world_scale = float(record.get("world_scale", 1.0))
    unscale = 1.0 if normalize else 1.0 / world_scale
    intrinsics = Intrinsics(focal, focal, 0.5 * width, 0.5 * height)
    fov_x = intrinsics.fov_x(width)
    has_masks = (root / "masks").is_dir()
    views: list[View] = []
    source = f"{root / POSES_BOUNDS} (hwf)"
    for i in range(n):
        name = image_name(i)
        stokes = mask = None
        if load_images:
            comps = [
                _read_rgb(root / folder / f"{name}.exr", height, width, source)
                for folder in IMAGE_DIRS
            ]
            image = np.zeros((height, width, 3, 4), dtype=np.float32)
            image[..., :3] = np.stack(comps, axis=-1)
            observed = np.ones((height, width, 3, 4), dtype=bool)
            observed[..., 3] = False  # NeISF stores no s3
            if has_masks:
                valid = _read_mask(root / "masks" / f"{name}.png", height, width)
                observed &= valid[:, :, :, None]
            stokes = torch.from_numpy(image).to(dtype)
            mask = torch.from_numpy(observed)
        c2w = poses.c2w[i].clone()
        c2w[:3, 3] *= unscale
        view = View(name, c2w, width, height, fov_x, stokes, intrinsics, mask)
        views.append(view_in_channels(view, list(_RGB), channels, str(root / IMAGE_DIRS[0])))
    if scene_bbox is None:
        r = BOUNDING_SPHERE_R
        scene_bbox = unscale * np.asarray(record.get("scene_bbox", [[-r] * 3, [r] * 3]))
    meta = {
        "format": "neisf",
        "layout": "neisf",
        "stokes_frame": "mitsuba_camera",
        "bounds": (unscale * poses.bounds).tolist(),
        "world_scale": world_scale if normalize else 1.0,
    }
    if unscale != 1.0:
        meta["world_from_format"] = np.diag([world_scale] * 3 + [1.0]).tolist()
    return make_dataset(root, views, list(channels or _RGB), scene_bbox, meta)


class NeisfReader(Reader):
    class Options(ReaderOptions):
        normalize: bool = True  # NeISF's world as stored (False: the world it was exported from)

    name = "neisf"
    detect, read = staticmethod(detect), staticmethod(read)
