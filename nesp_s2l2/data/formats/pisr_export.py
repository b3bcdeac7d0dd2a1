"""Write a dataset of ours as PISR's raw captures (github.com/GCChen97/PISR,
``datasets/pol_dtu.py`` with ``has_raw: true``).

Written on PISR's terms, without the reader's code (:mod:`nesp_s2l2.data.formats.pisr`):

- ``raw/NNN.npy``: the mono DoFP mosaic a sensor with PISR's cell layout (``calc_aop_dop`` in
  ``systems/loss_pol.py``: 90° top-left, 45° top-right, 135° bottom-left, 0° bottom-right)
  records of our Stokes, I_θ = ½ (s0 + s1 cos 2θ + s2 sin 2θ) with θ from image right towards
  image up (PISR's AoP = ½ atan2(s2, s1) in that sense), on the mean of R, G, B (a mono sensor),
  as 12-bit integers (uint16, 0..4095) scaled so the brightest pixel of the set is 4095;
- ``gamma1.0.txt`` (linear frames), ``image/NNN.png`` (an 8-bit preview at half size);
- ``intrinsics.npz``: ``camera_matrix`` of the half-size per-angle image (PISR doubles it:
  our K with fx, fy, cx, cy halved, pixel centres at +0.5 as in PISR), ``dist_coeffs``
  (k1, k2, p1, p2, k3);
- ``cameras_sphere.npz``: ``world_mat_i`` = K [R | t] (OpenCV world-to-camera: our OpenGL camera
  axes with y and z negated), ``scale_mat_i``: the sphere around our scene box → unit sphere;
- ``nesp_export.json``: our splits, ``stokes_scale`` (the radiance of a full-scale raw value,
  what raw / 4095 = 1 stands for) and the scene box in the normalized world.

The views need one shared camera model (PISR has one ``intrinsics.npz``) and even sizes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from nesp_s2l2.data.formats.common import (
    all_views,
    sphere_normalization,
    write_export_record,
    write_preview_png,
)
from nesp_s2l2.data.types import PolarDataset

__all__ = ["export", "pisr_mosaic"]

_GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])
# PISR's calc_aop_dop: I90 at (even row, even col), I45 (even, odd), I135 (odd, even), I0 (odd, odd)
_CELL_DEG = np.array([[90.0, 45.0], [135.0, 0.0]])


def pisr_mosaic(s0: np.ndarray, s1: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """The intensities ``(H, W)`` PISR's sensor layout records of Stokes images ``(H, W)``."""
    h, w = s0.shape
    theta = np.deg2rad(np.tile(_CELL_DEG, (h // 2, w // 2)))
    return 0.5 * (s0 + s1 * np.cos(2.0 * theta) + s2 * np.sin(2.0 * theta))


def export(dataset: PolarDataset, out: Path) -> None:
    """Write ``dataset`` (R, G, B or mono, one shared camera model) into ``out``."""
    if list(dataset.channels) not in (["R", "G", "B"], ["mono"]):
        raise ValueError(
            f"{dataset.root}: PISR records a mono sensor; this dataset has channels "
            f"{dataset.channels} (R, G, B or mono needed)"
        )
    views = all_views(dataset)
    intrinsics = [v.camera_intrinsics() for v in views]
    if any(i != intrinsics[0] for i in intrinsics):
        raise ValueError(f"{dataset.root}: PISR has one intrinsics.npz; these views differ")
    intr = intrinsics[0]
    for view in views:
        if view.stokes is None or view.height % 2 or view.width % 2:
            raise ValueError(
                f"{dataset.root}: view {view.name!r} needs a Stokes image of even size for a "
                f"2x2 polarizer mosaic (got {view.width}x{view.height})"
            )
    for sub in ("raw", "image"):
        (out / sub).mkdir()
    mono = [v.stokes.double().numpy().mean(axis=2) for v in views]  # (H, W, 4)
    mosaics = [pisr_mosaic(m[..., 0], m[..., 1], m[..., 2]) for m in mono]
    white = max(float(m.max()) for m in mosaics) or 1.0
    scale_mat, normalized = sphere_normalization(dataset.scene_bbox)
    K_half = np.array(
        [[intr.fl_x / 2, 0.0, intr.cx / 2], [0.0, intr.fl_y / 2, intr.cy / 2], [0.0, 0.0, 1.0]]
    )
    K4 = np.eye(4)
    K4[:3, :3] = K_half
    np.savez(
        out / "intrinsics.npz",
        camera_matrix=K_half,
        dist_coeffs=np.array([intr.k1, intr.k2, intr.p1, intr.p2, intr.k3]),
    )
    (out / "gamma1.0.txt").write_text("1.0\n")
    cameras: dict[str, np.ndarray] = {}
    names = [f"{i:03d}" for i in range(len(views))]
    for i, (view, name) in enumerate(tqdm(list(zip(views, names, strict=True)), desc="pisr")):
        raw = np.clip(np.round(mosaics[i] / white * 4095.0), 0, 4095).astype(np.uint16)
        np.save(out / "raw" / f"{name}.npy", raw)
        s0 = mono[i][..., 0]
        half = 0.25 * (s0[0::2, 0::2] + s0[0::2, 1::2] + s0[1::2, 0::2] + s0[1::2, 1::2])
        write_preview_png(out / "image" / f"{name}.png", half[:, :, None], white * 2.0)
        c2w_cv = view.c2w.double().numpy() @ _GL_TO_CV
        cameras[f"world_mat_{i}"] = K4 @ np.linalg.inv(c2w_cv)
        cameras[f"scale_mat_{i}"] = scale_mat
    np.savez(out / "cameras_sphere.npz", **cameras)
    write_export_record(out, dataset, "pisr", names, stokes_scale=white, scene_bbox=normalized)
