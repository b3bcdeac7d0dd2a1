"""NeRSP's datasets, SMVP3D (synthetic) and RMVP3D (real) (Han et al., CVPR 2024;
github.com/PRIS-CV/NeRSP).

Follows ``OurDataloader.__init__`` and ``OurDataloader.poses_from_colmap`` in
``models/dataio/ours_data.py`` (``data_type = 'ours_real'`` / ``'ours_synthetic'``):

- files: ``s0/NNNN.npy``, ``s1/NNNN.npy``, ``s2/NNNN.npy`` (``(H, W, 3)`` floats, RGB),
  ``image/NNNN.png`` (NeRSP counts the views by listing this folder), ``input_azimuth_maps/
  NNNN.png`` (16-bit; channel 0 of ``cv2.imread(..., -1)``, i.e. the file's blue, is the
  azimuth × 65535 / π, the alpha channel the object mask), ``cameras.npz`` in IDR layout with
  0-based keys ``world_mat_i``, ``scale_mat_i`` (file NNNN = i, 4 digits);
- **Stokes scale.** The ``.npy`` files hold s0, s1, s2 at the renderer's / polanalyser's scale;
  NeRSP's loader multiplies each by ½ (``load_rgb_npy(...) * 0.5``). This reader does not:
  NeRSP's s0 is ½ of ours;
- **Stokes frame.** Kept as stored: the camera frame x = image right, y = image up (Mitsuba's,
  polanalyser's). NeRSP's model (``stokes_fac_from_normal`` in ``models/polarization.py``, taken
  from PANDORA) renders Stokes in the world-referenced frame x_o = normalize(−o_y, o_x, 0),
  y_o = x_o × o with s2 negated: our camera frame only while the camera is not rolled about a
  world ±z up (docs/formats.md);
- **azimuth.** NeRSP's tangent ``r1 sin a − r2 cos a`` (r1, r2 = the camera's x right and y
  down axes) makes the azimuth a the angle from image right towards image DOWN of the
  polarization (diffuse) direction: a = −AoLP of our frame (mod π). The maps are not needed
  for the Stokes images and are read here only for their masks;
- **cameras.** ``P_i = world_mat_i @ scale_mat_i``; like NeRSP, K is view 0's and each pose is
  decomposed from its own P (OpenCV camera-to-world, the normalized world, objects inside
  the unit sphere; NeRSP's object box ±1.01);
- **pixels.** NeRSP's rays go through integer pixel coordinates (``meshgrid(range(W), ...)``);
  this reader traces col + 0.5 with K's cx, cy unchanged (docs/interfaces.md): half a pixel apart.

NeRSP's own ``data_type = 'pandora'`` branch reads ``images_stokes/{i:02d}_s0.hdr`` for
i = 1..N next to 0-based ``world_mat_{i-1}``, while PANDORA names both by the same number: a
PANDORA folder does not load there as it is. ``mask_background=True`` marks pixels outside the
object masks unobserved.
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
from nesp_s2l2.data.training_set import view_in_channels
from nesp_s2l2.data.types import PolarDataset, View

__all__ = ["detect", "read", "CHANNELS", "COMPONENTS"]

CHANNELS = ["R", "G", "B"]
COMPONENTS = ("s0", "s1", "s2")


def detect(root: Path) -> bool:
    """``s0/ s1/ s2/`` folders of ``.npy`` files next to a ``cameras.npz``."""
    return (root / "cameras.npz").is_file() and all(
        (root / c).is_dir() and any((root / c).glob("*.npy")) for c in COMPONENTS
    )


def _numbered(folder: Path, suffix: str) -> list[str]:
    return sorted(
        (p.stem for p in folder.glob(f"*{suffix}") if re.fullmatch(r"\d+", p.stem)), key=int
    )


def _object_mask(path: Path, shape: tuple[int, int]) -> np.ndarray:
    """NeRSP's ``cv2.imread(...)[..., -1].astype(bool)``: the azimuth map's alpha > 0."""
    import imageio.v3 as iio

    image = np.asarray(iio.imread(path))
    if image.ndim != 3 or image.shape[2] != 4:
        raise ValueError(f"{path}: a NeRSP azimuth map has 4 channels (alpha = object mask)")
    if image.shape[:2] != shape:
        raise ValueError(
            f"{path}: azimuth map is {image.shape[1]}x{image.shape[0]} pixels, the Stokes "
            f"images {shape[1]}x{shape[0]}"
        )
    return image[..., 3] > 0


def _load_component(path: Path, shape: tuple[int, ...] | None) -> np.ndarray:
    try:
        value = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable .npy file ({exc})") from None
    if value.ndim != 3 or value.shape[2] != 3:
        raise ValueError(f"{path}: expected an (H, W, 3) RGB array, got {value.shape}")
    if shape is not None and value.shape != shape:
        raise ValueError(f"{path}: shape {value.shape}, its s0 file has {shape}")
    return value.astype(np.float64)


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
    """Read a NeRSP folder (module docstring) into our conventions; ``normalize``: the
    unit-sphere world of its loader (True) or the world of ``world_mat`` (False: cameras from
    ``world_mat`` alone, the box through the first ``scale_mat``)."""
    cams_path = root / "cameras.npz"
    arrays = load_npz(cams_path)
    names = _numbered(root / "s0", ".npy")
    counts = {f"{c}/*.npy": len(_numbered(root / c, ".npy")) for c in COMPONENTS}
    counts[f"{cams_path.name} world_mat_*"] = sum(
        1 for k in arrays if re.fullmatch(r"world_mat_\d+", k)
    )
    for folder in ("image", "input_azimuth_maps"):
        if (root / folder).is_dir():
            counts[f"{folder}/*.png"] = len(_numbered(root / folder, ".png"))
    check_view_count(counts, root)
    record = read_export_record(root, "nersp") or {}
    scale = float(record.get("stokes_scale", 1.0))
    K0 = None
    scale_mats = []
    views: list[View] = []
    for i, name in enumerate(names):
        world_mat = npz_array(arrays, f"world_mat_{i}", cams_path)
        scale_mat = npz_array(arrays, f"scale_mat_{i}", cams_path, (4, 4))
        if world_mat.shape not in ((3, 4), (4, 4)):
            raise ValueError(
                f"{cams_path}: key 'world_mat_{i}' has shape {world_mat.shape}, expected (4, 4)"
            )
        scale_mats.append(scale_mat)
        K, c2w_cv = decompose_projection(
            idr_projection(world_mat, scale_mat, normalize),
            f"{cams_path}: world_mat_{i} @ scale_mat_{i}",
        )
        K0 = K if K0 is None else K0  # NeRSP: one camera matrix, view 0's
        files = [root / c / f"{name}.npy" for c in COMPONENTS]
        s0 = _load_component(files[0], None) if load_images else None
        if s0 is None:
            header = np.load(files[0], mmap_mode="r")
            height, width = header.shape[:2]
        else:
            height, width = s0.shape[:2]
        intr = intrinsics_from_K(K0, f"{cams_path}: world_mat_0")
        stokes = mask = None
        if s0 is not None:
            image = np.zeros((height, width, 3, 4), np.float64)
            image[..., 0] = s0
            image[..., 1] = _load_component(files[1], s0.shape)
            image[..., 2] = _load_component(files[2], s0.shape)
            image *= scale
            observed = None
            azimuth = root / "input_azimuth_maps" / f"{name}.png"
            if mask_background and azimuth.is_file():
                observed = _object_mask(azimuth, (height, width))
            stokes = torch.from_numpy(image).to(dtype)
            mask = linear_mask(image.shape, observed)
        view = opencv_view(name, c2w_cv, intr, (width, height), stokes, mask)
        views.append(view_in_channels(view, CHANNELS, channels, str(files[0])))
    if scene_bbox is None:
        scene_bbox = record.get("scene_bbox", [[-1.01] * 3, [1.01] * 3])  # NeRSP's object box
        if not normalize:
            scene_bbox = box_through(scene_bbox, scale_mats[0])
    meta = {
        "format": "nersp",
        "layout": "nersp",
        "stokes_frame": "mitsuba_camera",
    }
    if normalize:
        meta["world_from_format"] = scale_mats[0].tolist()
    return make_dataset(root, views, list(channels or CHANNELS), scene_bbox, meta)


class NerspReader(Reader):
    Options = IdrOptions

    name = "nersp"
    detect, read = staticmethod(detect), staticmethod(read)
