"""Write a dataset of ours in PANDORA's processed layout, as PANDORA's own captures are
(github.com/akshatdave/pandora, ``dataio/Ours.py`` ``SceneDataset`` with ``processed=True``).

Written on PANDORA's terms, without the reader's code (:mod:`nesp_s2l2.data.formats.pandora`):

- ``images_stokes/NN_s0.hdr``, ``NN_s0p1.hdr``, ``NN_s0p2.hdr``: s0, s0 + s1, s0 + s2 of our
  camera-frame Stokes (polanalyser's frame and scale, which PANDORA's loader halves and
  differences), RGBE; NN = 01, 02, … (zero-padded, so that PANDORA's string sort of the
  ``scale_mat_`` keys is also the numeric order);
- ``cameras.npz``: ``world_mat_NN`` = K [R | t] (4 × 4, R, t the OpenCV world-to-camera: x
  right, y down, z forward, = OpenGL camera axes with y and z negated) and ``scale_mat_NN``, the
  IDR normalization: the sphere around our ``scene_bbox`` (centre, half diagonal) → the unit
  sphere. K keeps our cx, cy (pixel centres at +0.5; PANDORA's rays go through integer pixel
  coordinates, half a pixel up-left of Mitsuba's pixel centres);
- ``images/NN.png``: an 8-bit preview of s0 at the HDRs' size (PANDORA reads the first one's
  size to scale K); ``pts3d.npz``: the scene box corners in the normalized world (PANDORA loads
  it for its viewer);
- ``nesp_export.json``: our splits and the scene box in the normalized world.

PANDORA's loader hard-codes the HDR size 2048 × 2448 (``raw_H, raw_W`` in ``SceneDataset``):
for another size, set those two numbers to the exported size before running its code.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from nesp_s2l2.data.formats.common import all_views, write_export_record, write_preview_png
from nesp_s2l2.data.formats.radiance_hdr import write_hdr
from nesp_s2l2.data.types import PolarDataset

__all__ = ["export"]

# OpenGL camera axes (x right, y up, z back) → PANDORA's / IDR's OpenCV axes (x right, y down,
# z forward): negate the y and z columns of the camera-to-world.
_GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def _normalization(dataset: PolarDataset) -> np.ndarray:
    """IDR's ``scale_mat``: the unit sphere → the sphere around the scene box."""
    box = np.asarray(dataset.scene_bbox, dtype=np.float64)
    centre = box.mean(axis=0)
    radius = 0.5 * float(np.linalg.norm(box[1] - box[0]))
    scale_mat = np.eye(4)
    scale_mat[:3, :3] *= radius
    scale_mat[:3, 3] = centre
    return scale_mat


def export(dataset: PolarDataset, out: Path) -> None:
    """Write ``dataset`` (RGB channels, images loaded) into the empty folder ``out``."""
    if list(dataset.channels) != ["R", "G", "B"]:
        raise ValueError(
            f"{dataset.root}: PANDORA stores R, G, B HDRs; this dataset has channels "
            f"{dataset.channels}"
        )
    views = all_views(dataset)
    for sub in ("images_stokes", "images"):
        (out / sub).mkdir()
    scale_mat = _normalization(dataset)
    cameras: dict[str, np.ndarray] = {}
    names = [f"{i + 1:02d}" for i in range(len(views))]
    white = max(float(v.stokes[..., 0].max()) for v in views if v.stokes is not None) or 1.0
    for view, name in tqdm(list(zip(views, names, strict=True)), desc="pandora", unit="view"):
        if view.stokes is None:
            raise ValueError(f"{dataset.root}: view {view.name!r} has no Stokes image")
        stokes = view.stokes.double().numpy()
        s0, s1, s2 = stokes[..., 0], stokes[..., 1], stokes[..., 2]
        write_hdr(out / "images_stokes" / f"{name}_s0.hdr", s0)
        write_hdr(out / "images_stokes" / f"{name}_s0p1.hdr", s0 + s1)
        write_hdr(out / "images_stokes" / f"{name}_s0p2.hdr", s0 + s2)
        write_preview_png(out / "images" / f"{name}.png", s0, white)
        intr = view.camera_intrinsics()
        if intr.distorted:
            raise ValueError(
                f"{dataset.root}: view {view.name!r} has lens distortion, which PANDORA's "
                "pinhole cameras.npz cannot hold"
            )
        K = np.eye(4)
        K[:3, :3] = [[intr.fl_x, 0.0, intr.cx], [0.0, intr.fl_y, intr.cy], [0.0, 0.0, 1.0]]
        c2w_cv = view.c2w.double().numpy() @ _GL_TO_CV
        cameras[f"world_mat_{name}"] = K @ np.linalg.inv(c2w_cv)
        cameras[f"scale_mat_{name}"] = scale_mat
    np.savez(out / "cameras.npz", **cameras)
    box = np.asarray(dataset.scene_bbox, dtype=np.float64)
    normalized = (box - scale_mat[:3, 3]) / scale_mat[0, 0]
    corners = np.array(
        [
            [normalized[i, 0], normalized[j, 1], normalized[k, 2]]
            for i in (0, 1)
            for j in (0, 1)
            for k in (0, 1)
        ]
    )
    np.savez(out / "pts3d.npz", pts3d=corners)
    write_export_record(out, dataset, "pandora", names, scene_bbox=normalized)
