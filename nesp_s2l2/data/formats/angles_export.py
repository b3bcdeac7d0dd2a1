"""Write a dataset in the ``angles`` layout (read back by :mod:`nesp_s2l2.data.formats.angles`):
what a camera behind a linear polarizer at 0°, 45°, 90° and 135° records of each view.

Written on the terms of the captures that layout holds (PIR-VPR's ``I-<angle>/`` folders and
IDR ``cameras.npz``), without the reader's code:

- ``I-00/ I-45/ I-90/ I-135/NNN.npy``: ``(H, W, C)`` float32 linear intensities
  I(θ) = ½ (s0 + s1 cos 2θ + s2 sin 2θ) of our camera-frame Stokes, θ counted from image right
  towards image up (the reader's default ``angle_sense: up``; floats are linear for any
  ``response``). A colour whose s0, s1 or s2 is unobserved in ``View.mask`` is NaN in every
  file (the reader marks non-finite values unobserved); NNN = 000, 001, … in
  :func:`~nesp_s2l2.data.formats.common.all_views` order;
- ``cameras.npz``: ``world_mat_i`` = K [R | t] (R, t the OpenCV world-to-camera: x right, y
  down, z forward) and ``scale_mat_i``, the IDR normalization (the sphere around our
  ``scene_bbox`` → the unit sphere), i = int(NNN); K keeps our cx, cy;
- ``masks/NNN.png`` (8-bit grey, 255 on the object) for views with an ``object_mask``;
- ``nesp_export.json``: our splits and the scene box in the normalized world.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from tqdm import tqdm

from nesp_s2l2.data.formats.common import all_views, sphere_normalization, write_export_record
from nesp_s2l2.data.types import PolarDataset

__all__ = ["export", "ANGLES_DEG"]

ANGLES_DEG = (0, 45, 90, 135)
# OpenGL camera axes (x right, y up, z back) → IDR's OpenCV axes (x right, y down, z forward).
_GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def export(dataset: PolarDataset, out: Path) -> None:
    """Write ``dataset`` (grey or RGB, images loaded) into the empty folder ``out``."""
    if len(dataset.channels) not in (1, 3):
        raise ValueError(
            f"{dataset.root}: the angles layout holds grey or R, G, B images; this dataset has "
            f"channels {dataset.channels}"
        )
    views = all_views(dataset)
    for angle in ANGLES_DEG:
        (out / f"I-{angle:02d}").mkdir()
    if any(v.object_mask is not None for v in views):
        (out / "masks").mkdir()
    scale_mat, normalized = sphere_normalization(dataset.scene_bbox)
    cameras: dict[str, np.ndarray] = {}
    names = [f"{i:03d}" for i in range(len(views))]
    for i, (view, name) in enumerate(
        tqdm(list(zip(views, names, strict=True)), desc="angles", unit="view")
    ):
        if view.stokes is None:
            raise ValueError(f"{dataset.root}: view {view.name!r} has no Stokes image")
        stokes = view.stokes.double().numpy()
        unobserved = (
            np.zeros(stokes.shape[:3], bool)
            if view.mask is None
            else ~view.mask[..., :3].numpy().all(axis=-1)
        )
        for angle in ANGLES_DEG:
            t = math.radians(angle)
            image = 0.5 * (
                stokes[..., 0] + stokes[..., 1] * math.cos(2 * t) + stokes[..., 2] * math.sin(2 * t)
            )
            image[unobserved] = np.nan
            np.save(out / f"I-{angle:02d}" / f"{name}.npy", image.astype(np.float32))
        if view.object_mask is not None:
            import imageio.v3 as iio

            grey = np.where(view.object_mask.numpy(), 255, 0).astype(np.uint8)
            iio.imwrite(out / "masks" / f"{name}.png", grey)
        intr = view.camera_intrinsics()
        if intr.distorted:
            raise ValueError(
                f"{dataset.root}: view {view.name!r} has lens distortion, which an IDR "
                "cameras.npz (a pinhole projection matrix) cannot hold"
            )
        K = np.eye(4)
        K[:3, :3] = [[intr.fl_x, 0.0, intr.cx], [0.0, intr.fl_y, intr.cy], [0.0, 0.0, 1.0]]
        c2w_cv = view.c2w.double().numpy() @ _GL_TO_CV
        cameras[f"world_mat_{i}"] = K @ np.linalg.inv(c2w_cv)
        cameras[f"scale_mat_{i}"] = scale_mat
    np.savez(out / "cameras.npz", **cameras)
    write_export_record(out, dataset, "angles", names, scene_bbox=normalized)
