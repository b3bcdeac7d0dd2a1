"""PISR's raw polarization captures (Chen et al., ECCV 2024; github.com/GCChen97/PISR).

Follows ``DTUDatasetBase.setup`` in ``datasets/pol_dtu.py`` (``has_raw: true``), with
``get_undistorted_ray_directions`` in ``models/ray_utils.py`` and ``calc_aop_dop`` in
``systems/loss_pol.py``:

- files: ``raw/NNN.npy`` (``(2h, 2w)`` uint16 12-bit DoFP mosaics of a mono IMX250MZR, cells
  90°, 45° / 135°, 0°), ``intrinsics.npz`` (``camera_matrix`` of the ``(h, w)`` per-angle
  images, ``dist_coeffs`` in OpenCV's order), ``cameras_sphere.npz`` (IDR ``world_mat_i``,
  ``scale_mat_i``, i = NNN), ``gamma<γ>.txt`` (the value is read from the NAME, as PISR does),
  ``image/NNN.png`` (RGB, ``(h, w)``) and ``mask/NNN.png`` (optional, ``(h, w)``);
- **Stokes.** PISR reads ``raw / (2^12 − 1)`` and undoes the capture gamma, ``** (1 / γ)``;
  so does this reader, then demosaics through :func:`nesp_s2l2.data.dofp.raw_to_stokes`
  (polanalyser's bilinear demosaicing; PISR itself fits each 2 × 2 cell, s0 = ΣI / 2,
  s1 = I0 − I90, s2 = I45 − I135: the same scale and frame). Raw values at 4095 are saturated
  (masked). s3 is never observed;
- **Stokes frame.** PISR's phase-angle loss (``calc_aop_loss_terms``) works in the OpenCV
  camera frame with the AoP from ``0.5 * atan2(s2, s1)`` and m = (sin φ, cos φ, ·) ⟂ the
  normal (x right, y DOWN), so the normal's image projection lies at φ from image right towards
  image UP: the AoP is polanalyser's, our camera frame. PISR has no world-referenced frame;
- **cameras.** ``scale_mat[:3, :3] *= scale_factor`` (PISR's ``dataset.scale_factor``), then
  ``P = world_mat @ scale_mat`` → IDR's ``load_K_Rt_from_P`` → OpenCV camera-to-world, turned
  into OpenGL by negating its y, z columns (``c2w_[:3, 1:3] *= -1``). The rays use
  ``camera_matrix`` (not the world_mat's K), with ``K[:2] *= 2`` for the full-resolution
  mosaic, and ``dist_coeffs`` through our undistortion (:mod:`nesp_s2l2.data.rays`; k1, k2,
  p1, p2, k3 — PISR's kornia path also takes the rational and tilt terms, refused here);
- **pixels.** PISR samples pixel centres at +0.5, as we do.

``mask_background=True`` marks pixels outside ``mask/`` (upsampled ×2) unobserved.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.data.formats.common import (
    Reader,
    ReaderOptions,
    box_through,
    check_view_count,
    decompose_projection,
    idr_projection,
    intrinsics_from_K,
    load_npz,
    make_dataset,
    npz_array,
    opencv_view,
    read_export_record,
)
from nesp_s2l2.data.training_set import view_in_channels
from nesp_s2l2.data.types import PolarDataset, View

__all__ = ["detect", "read", "SENSOR", "WHITE_LEVEL"]

SENSOR = "IMX250MZR"
WHITE_LEVEL = 2**12 - 1  # PISR: raw / (2**12 - 1)
CHANNELS = ["mono"]


def detect(root: Path) -> bool:
    """``raw/*.npy`` next to an ``intrinsics.npz``."""
    raw = root / "raw"
    return (root / "intrinsics.npz").is_file() and raw.is_dir() and any(raw.glob("*.npy"))


def read_gamma(root: Path) -> float:
    """PISR's capture gamma: the name of the first ``gamma*`` file, ``gamma2.2.txt`` → 2.2."""
    found = sorted(root.glob("gamma*"))
    if not found:
        raise FileNotFoundError(
            f"{root}: no gamma<value>.txt file (PISR reads the capture gamma from its name; "
            "gamma1.0.txt for linear raw frames)"
        )
    text = found[0].name
    try:  # os.path.splitext(basename)[0][5:], as PISR: gamma2.2.txt -> 2.2, gamma2.2 -> 2
        gamma = float(Path(text).stem[5:])
    except ValueError:
        raise ValueError(f"{found[0]}: no gamma value in the file name {text!r}") from None
    if not gamma > 0:
        raise ValueError(f"{found[0]}: gamma must be > 0, got {gamma}")
    return gamma


def _raw_stokes(path: Path, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """(Stokes ``(H, W, 1, 4)``, mask) of one PISR raw mosaic."""
    from nesp_s2l2.data.dofp import check_mosaic_shape, observed_mask, raw_to_stokes

    try:
        raw = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable .npy file ({exc})") from None
    check_mosaic_shape(raw.shape, SENSOR, str(path))
    if raw.dtype.kind not in "ui" or raw.max() > WHITE_LEVEL:
        raise ValueError(
            f"{path}: PISR raw frames are 12-bit integers (0..{WHITE_LEVEL}), got {raw.dtype} "
            f"up to {raw.max()}"
        )
    linear = raw.astype(np.float64) / WHITE_LEVEL
    if gamma != 1.0:
        linear = linear ** (1.0 / gamma)
    stokes = np.zeros(raw.shape + (1, 4), np.float64)
    stokes[:, :, 0, :3] = raw_to_stokes(linear, SENSOR)
    return stokes, observed_mask(raw.astype(np.uint16), SENSOR, white_level=WHITE_LEVEL)


def _object_mask(path: Path, shape: tuple[int, int]) -> np.ndarray:
    import imageio.v3 as iio

    grey = np.asarray(iio.imread(path))
    grey = grey[..., 0] if grey.ndim == 3 else grey
    if (2 * grey.shape[0], 2 * grey.shape[1]) != shape:
        raise ValueError(
            f"{path}: mask is {grey.shape[1]}x{grey.shape[0]} pixels, expected half the raw "
            f"mosaic's {shape[1]}x{shape[0]}"
        )
    return np.repeat(np.repeat(grey > 0, 2, axis=0), 2, axis=1)


def read(
    root: Path,
    *,
    channels: list[str] | None = None,
    load_images: bool = True,
    scene_bbox: Any = None,
    dtype: torch.dtype = torch.float32,
    cameras_file: str = "cameras_sphere.npz",
    scale_factor: float = 1.0,
    mask_background: bool = False,
    normalize: bool = True,
) -> PolarDataset:
    """Read a PISR folder (module docstring) into our conventions; ``normalize``: the
    unit-sphere world of its loader (True) or the world of ``world_mat`` (False: cameras from
    ``world_mat`` alone, the box through the first ``scale_mat``)."""
    intr_path, cams_path = root / "intrinsics.npz", root / cameras_file
    intr_arrays, cams = load_npz(intr_path), load_npz(cams_path)
    K_half = npz_array(intr_arrays, "camera_matrix", intr_path, (3, 3))
    dist = npz_array(intr_arrays, "dist_coeffs", intr_path)
    K_full = K_half.copy()
    K_full[:2] *= 2.0  # PISR: [1024, 1224] -> [2048, 2448]
    intr = intrinsics_from_K(K_full, f"{intr_path}: camera_matrix", dist.ravel())
    indices = sorted({int(m.group(1)) for k in cams if (m := re.fullmatch(r"world_mat_(\d+)", k))})
    raws = sorted(p.stem for p in (root / "raw").glob("*.npy"))
    check_view_count({f"{cams_path.name} world_mat_*": len(indices), "raw/*.npy": len(raws)}, root)
    gamma = read_gamma(root) if load_images else 1.0
    record = read_export_record(root, "pisr") or {}
    scale = float(record.get("stokes_scale", 1.0))
    views: list[View] = []
    scale_mats = []
    for idx in indices:
        world_mat = npz_array(cams, f"world_mat_{idx}", cams_path)
        scale_mat = npz_array(cams, f"scale_mat_{idx}", cams_path, (4, 4)).copy()
        scale_mat[:3, :3] *= scale_factor
        scale_mats.append(scale_mat)
        if world_mat.shape not in ((3, 4), (4, 4)):
            raise ValueError(
                f"{cams_path}: key 'world_mat_{idx}' has shape {world_mat.shape}, expected (4, 4)"
            )
        _, c2w_cv = decompose_projection(
            idr_projection(world_mat, scale_mat, normalize),
            f"{cams_path}: world_mat_{idx} @ scale_mat_{idx}",
        )
        name = f"{idx:03d}"
        path = root / "raw" / f"{name}.npy"
        if not path.is_file():
            raise FileNotFoundError(f"{path}: not found (camera world_mat_{idx} of {cams_path})")
        stokes = mask = None
        if load_images:
            image, observed = _raw_stokes(path, gamma)
            height, width = image.shape[:2]
            mask_file = root / "mask" / f"{name}.png"
            if mask_background and mask_file.is_file():
                observed = observed & _object_mask(mask_file, (height, width))[:, :, None, None]
            stokes = torch.from_numpy(image * scale).to(dtype)
            mask = torch.from_numpy(observed)
        else:
            height, width = np.load(path, mmap_mode="r").shape[:2]
        view = opencv_view(name, c2w_cv, intr, (width, height), stokes, mask)
        views.append(view_in_channels(view, CHANNELS, channels, str(path)))
    if scene_bbox is None:
        scene_bbox = record.get("scene_bbox", [[-1.0] * 3, [1.0] * 3])  # PISR: radius 1.0
        if not normalize:
            scene_bbox = box_through(scene_bbox, scale_mats[0])
    meta = {
        "format": "pisr",
        "layout": "pisr",
        "stokes_frame": "mitsuba_camera",
        "gamma": gamma,
    }
    if normalize:
        meta["world_from_format"] = scale_mats[0].tolist()
    return make_dataset(root, views, list(channels or CHANNELS), scene_bbox, meta)


class PisrReader(Reader):
    class Options(ReaderOptions):
        cameras_file: str = "cameras_sphere.npz"  # the IDR cameras file in the folder
        scale_factor: float = 1.0  # PISR's dataset.scale_factor (scale_mat[:3, :3] *= it)
        mask_background: bool = False  # pixels outside mask/ unobserved
        normalize: bool = True  # IDR's unit-sphere world (False: the world of world_mat)

    name = "pisr"
    detect, read = staticmethod(detect), staticmethod(read)
