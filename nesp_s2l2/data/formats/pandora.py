"""PANDORA's processed captures (Dave et al., ECCV 2022; github.com/akshatdave/pandora).

Follows ``SceneDataset.__init__`` in ``dataio/Ours.py`` (``processed=True``), with IDR's
``load_K_Rt_from_P`` (``utils/rend_util.py``) and the acquisition of ``src/acquisition.py``:

- files: ``images_stokes/NN_s0.hdr``, ``NN_s0p1.hdr``, ``NN_s0p2.hdr`` (RGBE, RGB), ``NN`` =
  ``int(name):02d`` for each ``scale_mat_<name>`` key of ``cameras.npz`` (IDR layout:
  ``world_mat_<name>`` = K [R | t] in pixels of the ``images/`` PNGs, ``scale_mat_<name>`` maps
  the unit sphere around the object into the world); ``images/`` (the RGB the cameras were
  calibrated on); ``mask/NN.png`` (RGBA, object where alpha > ½, ``load_mask_from_rembg``),
  ``mask_corrections/NN.png`` overriding it;
- **Stokes scale.** The HDRs hold polanalyser's ``calcStokes`` output of the raw frames
  (s0 = I0 + I90, our scale: a pixel behind a polarizer at θ records ½ (s0 + s1 cos 2θ + s2 sin 2θ))
  as s0, s0 + s1, s0 + s2 (sums, so that RGBE, which cannot hold negatives, stores them).
  PANDORA's loader multiplies every file by ½ (``s0 = 0.5*load_rgb(...)``, the same ½ as
  ``preprocess_raw(img_raw, 0.5)`` on raw frames), then s1 = s0p1 − s0, s2 = s0p2 − s0. This
  reader does not halve: s0 = file s0, so PANDORA's s0 is ½ of ours;
- **Stokes frame.** The HDRs come from a Sony IMX250MYR sensor through polanalyser with the
  cell angles 90, 45 / 135, 0 (``demosaic_color_and_upsample``): polanalyser's frame, which is
  the Mitsuba camera frame (x = image right, y = image up; :mod:`nesp_s2l2.data.dofp`). Kept as
  is. PANDORA's *model* (``stokes_from_normal_rad`` in ``src/polarization.py``) uses a
  world-referenced frame instead: x_o = normalize(−o_y, o_x, 0) (o = −d), y_o = x_o × o, with
  s2 negated, i.e. our camera frame only while the camera's up vector is the projection of world
  ±z; a camera rolled by ψ is off by ψ in AoLP (docs/formats.md);
- **cameras.** ``P = world_mat @ scale_mat`` is decomposed into K and an OpenCV camera-to-world
  (x right, y down, z forward) in the normalized world (inside the unit sphere); K is scaled
  from the ``images/`` PNG to the HDRs' height as PANDORA's ``scale_int`` does (its loader
  hard-codes the HDR size 2048 × 2448, ``raw_H, raw_W``; this reader uses the files' size);
- **pixels.** PANDORA's ``get_rays`` traces pixel col through x = col (``linspace(0, W-1, W)``);
  this reader keeps K's cx, cy and traces col + 0.5 (docs/interfaces.md): half a pixel from PANDORA.

``meta["world_from_format"]`` is the first view's ``scale_mat`` (normalized → original world).
``normalize=False`` keeps the original world instead: each camera from ``world_mat`` alone and
the box through ``scale_mat`` (what training at our own settings wants for a dataset exported
from ours, docs/formats.md "Training on other layouts").
``mask_background=True`` marks pixels outside the object masks unobserved (default: every pixel
observed; s3 never is).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.data.formats.common import (
    IdrOptions,
    Reader,
    box_through,
    check_view_count,
    decompose_projection,
    idr_projection,
    intrinsics_from_K,
    linear_mask,
    load_npz,
    make_dataset,
    npz_array,
    opencv_view,
    read_export_record,
)
from nesp_s2l2.data.formats.radiance_hdr import hdr_size, read_hdr
from nesp_s2l2.data.training_set import view_in_channels
from nesp_s2l2.data.types import PolarDataset, View

__all__ = ["detect", "read", "CHANNELS", "SUFFIXES"]

CHANNELS = ["R", "G", "B"]
SUFFIXES = ("s0", "s0p1", "s0p2")  # s0, s0 + s1, s0 + s2
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".exr")


def detect(root: Path) -> bool:
    """``images_stokes/*_s0.hdr`` next to a ``cameras.npz``."""
    stokes = root / "images_stokes"
    return (root / "cameras.npz").is_file() and stokes.is_dir() and any(stokes.glob("*_s0.hdr"))


def _view_names(arrays: dict[str, np.ndarray], path: Path) -> list[str]:
    names = [k[len("scale_mat_") :] for k in arrays if k.startswith("scale_mat_")]
    if not names:
        raise ValueError(f"{path}: missing key 'scale_mat_<view>' (no scale_mat_ keys at all)")
    bad = [n for n in names if not re.fullmatch(r"\d+", n)]
    if bad:
        raise ValueError(
            f"{path}: key 'scale_mat_{bad[0]}': PANDORA names views by number "
            "(images_stokes/<int(name):02d>_s0.hdr)"
        )
    return sorted(names, key=int)


def _first_image_size(root: Path) -> tuple[int, int] | None:
    """(width, height) of the first ``images/`` picture (what the cameras were calibrated
    on), or None without one."""
    folder = root / "images"
    if not folder.is_dir():
        return None
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in _IMAGE_SUFFIXES)
    if not files:
        return None
    from PIL import Image

    with Image.open(files[0]) as im:
        return im.size


def _object_mask(root: Path, tag: str, shape: tuple[int, int]) -> np.ndarray | None:
    """PANDORA's ``load_mask_from_rembg``: alpha > ½ of ``mask_corrections/NN.png`` or
    ``mask/NN.png``; None when neither exists."""
    import imageio.v3 as iio

    for folder in ("mask_corrections", "mask"):
        path = root / folder / f"{tag}.png"
        if path.is_file():
            image = np.asarray(iio.imread(path))
            if image.ndim != 3 or image.shape[2] != 4:
                raise ValueError(f"{path}: a PANDORA mask is RGBA (object where alpha > 0.5)")
            if image.shape[:2] != shape:
                raise ValueError(
                    f"{path}: mask is {image.shape[1]}x{image.shape[0]} pixels, its HDRs "
                    f"{shape[1]}x{shape[0]}"
                )
            alpha = image[..., 3].astype(np.float64) / np.iinfo(image.dtype).max
            return alpha > 0.5
    return None


def read(
    root: Path,
    *,
    channels: list[str] | None = None,
    load_images: bool = True,
    scene_bbox: Any = None,
    dtype: torch.dtype = torch.float32,
    mask_background: bool = False,
    normalize: bool = True,
) -> PolarDataset:
    """Read a PANDORA folder (module docstring) into our conventions; ``normalize``: the
    unit-sphere world of PANDORA's loader (True) or the world of ``world_mat`` (False)."""
    cams_path = root / "cameras.npz"
    arrays = load_npz(cams_path)
    names = _view_names(arrays, cams_path)
    tags = [f"{int(n):02d}" for n in names]
    stokes_dir = root / "images_stokes"
    counts = {f"{cams_path.name} scale_mat_*": len(names)}
    for suffix in SUFFIXES:
        counts[f"images_stokes/*_{suffix}.hdr"] = len(list(stokes_dir.glob(f"*_{suffix}.hdr")))
    check_view_count(counts, root)
    record = read_export_record(root, "pandora") or {}
    scale = float(record.get("stokes_scale", 1.0))
    calibrated = _first_image_size(root)
    views: list[View] = []
    scale_mats: list[np.ndarray] = []
    for name, tag in zip(names, tags, strict=True):
        world_mat = npz_array(arrays, f"world_mat_{name}", cams_path)
        scale_mat = npz_array(arrays, f"scale_mat_{name}", cams_path, (4, 4))
        if world_mat.shape not in ((3, 4), (4, 4)):
            raise ValueError(
                f"{cams_path}: key 'world_mat_{name}' has shape {world_mat.shape}, "
                "expected (4, 4) or (3, 4)"
            )
        scale_mats.append(scale_mat)
        P = idr_projection(world_mat, scale_mat, normalize)
        K, c2w_cv = decompose_projection(P, f"{cams_path}: world_mat_{name} @ scale_mat_{name}")
        files = [stokes_dir / f"{tag}_{suffix}.hdr" for suffix in SUFFIXES]
        sizes = [hdr_size(f) for f in files]
        for f, size in zip(files[1:], sizes[1:], strict=True):
            if size != sizes[0]:
                raise ValueError(
                    f"{f}: HDR is {size[0]}x{size[1]} pixels, {files[0].name} "
                    f"{sizes[0][0]}x{sizes[0][1]}"
                )
        width, height = sizes[0]
        if calibrated is not None and calibrated[0] * height != calibrated[1] * width:
            raise ValueError(
                f"{files[0]}: HDR is {width}x{height} pixels, not the aspect of the images/ "
                f"pictures ({calibrated[0]}x{calibrated[1]}) its camera was calibrated on"
            )
        K = K.copy()
        if calibrated is not None:  # PANDORA's scale_int: K from the PNG's to the HDR's size
            K[:2] *= height / calibrated[1]
        intr = intrinsics_from_K(K, f"{cams_path}: world_mat_{name}")
        stokes = mask = None
        if load_images:
            s0, s0p1, s0p2 = (read_hdr(f).astype(np.float64) for f in files)
            image = np.zeros((height, width, 3, 4), np.float64)
            image[..., 0] = s0
            image[..., 1] = s0p1 - s0
            image[..., 2] = s0p2 - s0
            image *= scale
            observed = _object_mask(root, tag, (height, width)) if mask_background else None
            stokes = torch.from_numpy(image).to(dtype)
            mask = linear_mask(image.shape, observed)
        view = opencv_view(tag, c2w_cv, intr, (width, height), stokes, mask)
        views.append(view_in_channels(view, CHANNELS, channels, str(files[0])))
    if scene_bbox is None:
        scene_bbox = record.get("scene_bbox", [[-1.0] * 3, [1.0] * 3])  # IDR: the unit sphere
        if not normalize:
            scene_bbox = box_through(scene_bbox, scale_mats[0])
    meta = {"format": "pandora", "layout": "pandora", "stokes_frame": "mitsuba_camera"}
    if normalize:
        meta["world_from_format"] = scale_mats[0].tolist()
    return make_dataset(root, views, list(channels or CHANNELS), scene_bbox, meta)


class PandoraReader(Reader):
    Options = IdrOptions

    name = "pandora"
    detect, read = staticmethod(detect), staticmethod(read)
