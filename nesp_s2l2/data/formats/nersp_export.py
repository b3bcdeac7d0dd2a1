"""Write a dataset of ours in NeRSP's layout, as its SMVP3D scenes are
(github.com/PRIS-CV/NeRSP, ``models/dataio/ours_data.py``, ``data_type = 'ours_synthetic'``).

Written on NeRSP's terms, without the reader's code (:mod:`nesp_s2l2.data.formats.nersp`):

- ``s0/ s1/ s2/NNNN.npy``: our camera-frame Stokes (x right, y up), float32 ``(H, W, 3)``, at
  our scale (NeRSP's loader halves them); NNNN = 0000, 0001, … (NeRSP's ``view_idx - 1``);
- ``input_azimuth_maps/NNNN.png``: 16-bit RGBA; R = G = B = a · 65535 / π with a the angle of
  the polarization direction from image right towards image DOWN (what NeRSP's tangent
  ``r1 sin a − r2 cos a`` assumes; r2 = the camera's down axis), from the mean of the colour
  channels' s1, s2; alpha 65535 everywhere (our datasets carry no object masks, so NeRSP's
  mask-based pixel selection takes every pixel);
- ``image/NNNN.png``: an 8-bit preview of s0 (NeRSP counts views by listing this folder);
- ``cameras.npz``: ``world_mat_i`` = K [R | t] (OpenCV world-to-camera: our OpenGL camera axes
  with y and z negated), ``scale_mat_i``: the sphere around our scene box → the unit sphere.
  NeRSP takes K from view 0 only, so every view must share the camera model. K keeps our cx,
  cy (NeRSP traces integer pixel coordinates: half a pixel up-left of Mitsuba's pixel centres);
- ``nesp_export.json``: our splits and the scene box in the normalized world.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from nesp_s2l2.data.formats.common import (
    all_views,
    sphere_normalization,
    write_export_record,
    write_png16,
    write_preview_png,
)
from nesp_s2l2.data.types import PolarDataset

__all__ = ["export", "nersp_azimuth"]

_GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])  # negate the camera's y and z axes


def nersp_azimuth(s1: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """NeRSP's azimuth in [0, π) of Stokes (s1, s2) in a frame x = image right, y = image up:
    measured from right towards image down, so the sense of s2 flips."""
    return np.mod(0.5 * np.arctan2(-s2, s1), np.pi)


def export(dataset: PolarDataset, out: Path) -> None:
    """Write ``dataset`` (R, G, B, images loaded, one shared camera model) into ``out``."""
    if list(dataset.channels) != ["R", "G", "B"]:
        raise ValueError(
            f"{dataset.root}: NeRSP stores R, G, B arrays; this dataset has channels "
            f"{dataset.channels}"
        )
    views = all_views(dataset)
    intrinsics = [v.camera_intrinsics() for v in views]
    if any(i != intrinsics[0] for i in intrinsics) or intrinsics[0].distorted:
        raise ValueError(
            f"{dataset.root}: NeRSP uses one undistorted camera matrix (view 0's); these views "
            "differ in intrinsics or have lens distortion"
        )
    for sub in ("s0", "s1", "s2", "image", "input_azimuth_maps"):
        (out / sub).mkdir()
    scale_mat, normalized = sphere_normalization(dataset.scene_bbox)
    intr = intrinsics[0]
    K = np.eye(4)
    K[:3, :3] = [[intr.fl_x, 0.0, intr.cx], [0.0, intr.fl_y, intr.cy], [0.0, 0.0, 1.0]]
    white = max(float(v.stokes[..., 0].max()) for v in views if v.stokes is not None) or 1.0
    cameras: dict[str, np.ndarray] = {}
    names = [f"{i:04d}" for i in range(len(views))]
    for i, (view, name) in enumerate(tqdm(list(zip(views, names, strict=True)), desc="nersp")):
        if view.stokes is None:
            raise ValueError(f"{dataset.root}: view {view.name!r} has no Stokes image")
        stokes = view.stokes.double().numpy()
        for k, comp in enumerate(("s0", "s1", "s2")):
            np.save(out / comp / f"{name}.npy", stokes[..., k].astype(np.float32))
        azimuth = nersp_azimuth(stokes[..., 1].mean(axis=2), stokes[..., 2].mean(axis=2))
        code = np.round(azimuth / np.pi * 65535.0).astype(np.uint16)
        png = np.stack([code, code, code, np.full_like(code, 65535)], axis=-1)
        write_png16(out / "input_azimuth_maps" / f"{name}.png", png)
        write_preview_png(out / "image" / f"{name}.png", stokes[..., 0], white)
        c2w_cv = view.c2w.double().numpy() @ _GL_TO_CV
        cameras[f"world_mat_{i}"] = K @ np.linalg.inv(c2w_cv)
        cameras[f"scale_mat_{i}"] = scale_mat
    np.savez(out / "cameras.npz", **cameras)
    write_export_record(out, dataset, "nersp", names, scene_bbox=normalized)
