"""A dataset of ours → NeISF's layout, as NeISF's README ("Dataset") asks for it.

Written on its own terms, not through :mod:`nesp_s2l2.data.formats.neisf`:

- ``poses_bounds.npy`` the way LLFF's ``imgs2poses`` writes it: from the camera's COLMAP /
  OpenCV camera-to-world [right, down, forward] to ``[c[:, 1], c[:, 0], -c[:, 2], t, hwf]``
  ("[-u, r, -t] from [r, -u, t]"), then (near, far) = the depth range of the scene box;
- if a camera lies further than NeISF's bounding sphere (radius 3) from the origin, the
  world is scaled about the origin as ``preprocess_camera_normalization.py`` scales it (all
  cameras within 3 / 1.1); the factor goes into ``nesp_export.json`` (``world_scale``);
- ``images_s{0,1,2}/img_NNN.exr``: R, G, B float channels of s0, s1, s2, in the camera frame
  Mitsuba renders (NeISF's ``calc_diffuse_stokes_mitsuba`` frame), total-intensity scale;
  s3 is dropped;
- ``masks/img_NNN.png``: 16-bit RGB, 65535 where every linear component of that colour is
  observed, else 0.

NeISF needs square pixels, a centred principal point, no distortion, one image size and focal
for all views, and even width and height (``renderutils.generate_rays_cam_coord``); anything
else is refused with the view named.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from nesp_s2l2.data.formats.common import all_views, write_export_record, write_png16
from nesp_s2l2.data.formats.llff_export import depth_range, hwf_focal, poses_bounds_row
from nesp_s2l2.data.types import PolarDataset, View
from nesp_s2l2.io.atomic import atomic_path
from nesp_s2l2.io.exr import write_exr_channels

__all__ = ["export"]

_SPHERE_R = 3.0  # NeISF mymodules/globals.py BOUNDING_SPHERE_R
_NORMALIZED_R = _SPHERE_R / 1.1  # preprocess_camera_normalization: R / cam_loc_max / 1.1


def _check_camera(view: View, first: View) -> float:
    """The view's focal length; ValueError naming the view where NeISF cannot hold it."""
    w, h = view.width, view.height
    where = f"view {view.name!r}"
    if w % 2 or h % 2:
        raise ValueError(f"{where}: NeISF needs even width and height, got {w}x{h}")
    focal = hwf_focal(view, "NeISF")
    f0 = first.camera_intrinsics().fl_x
    if (w, h) != (first.width, first.height) or abs(focal - f0) > 1e-9 * f0:
        raise ValueError(
            f"{where}: NeISF needs one size and focal for all views: {w}x{h} f={focal}, "
            f"view {first.name!r} {first.width}x{first.height} f={f0}"
        )
    return focal


def export(dataset: PolarDataset, out: Path) -> None:
    """Write ``dataset`` (every split, in split order) to ``out`` in NeISF's layout."""
    out = Path(out)
    views = all_views(dataset)
    if not views:
        raise ValueError(f"{dataset.root}: no views to export")
    if list(dataset.channels) != ["R", "G", "B"]:
        raise ValueError(
            f"{dataset.root}: NeISF stores R, G, B images; the dataset has "
            f"channels {dataset.channels}"
        )
    focal = [_check_camera(v, views[0]) for v in views][0]
    for v in views:
        if v.stokes is None:
            raise ValueError(f"view {v.name!r}: has no Stokes image to export")
    centres = torch.stack([torch.as_tensor(v.c2w, dtype=torch.float64)[:3, 3] for v in views])
    reach = float(torch.linalg.vector_norm(centres, dim=-1).max())
    scale = 1.0 if reach <= _SPHERE_R else _NORMALIZED_R / reach
    box = scale * dataset.scene_bbox.to(torch.float64).numpy()
    hwf = (float(views[0].height), float(views[0].width), focal)
    for folder in ("images_s0", "images_s1", "images_s2", "masks"):
        (out / folder).mkdir(parents=True, exist_ok=True)
    rows, names = [], []
    for i, view in enumerate(tqdm(views, desc="neisf export", unit="view", leave=False)):
        name = f"img_{i + 1:03d}"
        c2w = torch.as_tensor(view.c2w, dtype=torch.float64)
        scaled = c2w.clone()
        scaled[:3, 3] *= scale
        rows.append(poses_bounds_row(c2w, scale, hwf, depth_range(scaled.numpy(), box)))
        stokes = torch.as_tensor(view.stokes).to(torch.float32).numpy()
        for k in range(3):
            write_exr_channels(
                out / f"images_s{k}" / f"{name}.exr",
                {c: stokes[:, :, ci, k] for ci, c in enumerate("RGB")},
            )
        if view.mask is None:
            valid = np.ones(stokes.shape[:3], dtype=bool)
        else:
            valid = view.mask[..., :3].all(dim=-1).numpy()
        write_png16(out / "masks" / f"{name}.png", np.where(valid, 65535, 0).astype(np.uint16))
        names.append(name)
    with atomic_path(out / "poses_bounds.npy") as tmp:
        with open(tmp, "wb") as f:
            np.save(f, np.stack(rows))
    write_export_record(out, dataset, "neisf", names, scene_bbox=box, extra={"world_scale": scale})
