"""NeSpoF's layouts (Kim et al., CVPR 2023; github.com/youngchan-k/NeSpoF) → :class:`PolarDataset`.

**Synthetic** (``transforms_{train,val,test}.json``, ``<λ>/<split>/r_N.exr``): a transforms-JSON
layout, read by :func:`nesp_s2l2.data.formats.nesp.read` (which knows wavelength folders).

**Real** (follows ``data/load_real.py``, ``_load_data`` and ``load_real_data``)::

    <root>/poses_bounds.npy          LLFF, N x 17 (:mod:`nesp_s2l2.data.formats.llff`)
    <root>/exr/<view>/<λ>.exr        channels s0, s1, s2, s3; one file per wavelength (nm)

- **Views and bands**: views are the sub-folders of ``exr/`` in sorted order, matched to the
  rows of ``poses_bounds.npy`` in order (``_load_data``); each view's files are its wavelength
  bands, channels named by the wavelength (:mod:`nesp_s2l2.data.spectral`). NeSpoF sorts the
  file names as strings; we sort by number (the same for its 450 … 650 nm).
- **Stokes scale**: as stored (``utils/data_preprocess_real.py``, ``polar_to_exr``: a least-
  squares fit of s0 … s3 to intensities / 65535 through the calibrated LCTF and waveplate
  model, s0 the total intensity), times NeSpoF's ``scale_factor`` option (default 1).
- **Stokes frame**: NeSpoF's loader declares the stored Stokes to be in its "measurement
  basis" (``utils/stokes_basis_rotate.py``, ``stokes_basis_cam`` used by ``meas2tgt``): at each
  pixel, x = ``coordinate_system(v)``'s x (the Duff et al. frame, Mitsuba's
  ``coordinate_system``) of the pixel's VIEWING direction v in camera coordinates, y the Duff
  y, z = v. On the optical axis v = (0, 0, −1) that is x = image right, y = image DOWN: the
  AoLP is measured from right towards down, the opposite sense to ours (right towards up, z =
  the propagation direction −v). So s2 and s3 change sign, and each pixel's frame turns from
  NeSpoF's Duff frame of v onto Mitsuba's camera frame (a second-order angle off-axis: below
  0.01° in NeSpoF's 612 × 512 real views, up to a few degrees at the corners of a 40° view).
  ``stokes_basis_cam`` builds v from a hard-coded sensor (612 × 512 pixels of 2.74 µm behind a
  35 mm lens, a 2.7° field, columns mirrored: column 0 looks right); we use each view's own
  pixel rays instead.
- **World basis**: NeSpoF rotates the measured Stokes into a world basis, x =
  ``coordinate_system(v_world)``'s x (``meas2tgt``), and trains on those;
  :func:`world_basis_angle` gives that rotation. It is 0, i.e. the world basis agrees with the
  camera's, when the camera's axes are the world's (looking along world −z, up = world +y);
  it equals the roll for a camera rolled about a view along world −z, and it jumps where v
  crosses the world's xy-plane (Duff's seam: horizontal views in a z-up world).
- **Cameras**: LLFF [down, right, back] → [right, up, back] (``load_real_data``); H, W from
  the images (``_load_data`` overwrites the hwf column's; we check they agree), focal from the
  hwf column, principal point (W/2, H/2). NeSpoF then rescales the world by 1 / (0.75 ·
  min near) and recentres it on the average camera; we keep the world as stored (so the
  directions and orientations stay the file's).
- **Pixel centres**: LLFF's ``get_rays`` traces (i − W/2, j − H/2) (integer corners); we use
  centres (i + 0.5, j + 0.5) (:class:`~nesp_s2l2.data.types.Intrinsics`).

A ``nesp_export.json`` (:func:`nesp_s2l2.data.formats.common.write_export_record`) restores our
splits and box; without it every 8th view is a test view
(:func:`~nesp_s2l2.data.formats.common.assign_splits`) and the box spans the views' near-far
frusta.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.data.formats import nesp
from nesp_s2l2.data.formats.common import Reader, make_dataset, read_export_record
from nesp_s2l2.data.formats.llff import POSES_BOUNDS, frustum_bbox, read_poses_bounds
from nesp_s2l2.data.rays import pixel_directions
from nesp_s2l2.data.spectral import band_name, check_wavelengths_nm
from nesp_s2l2.data.types import Intrinsics, PolarDataset, View
from nesp_s2l2.frames import camera_frame, duff_frame, frame_from_columns, rotate_stokes
from nesp_s2l2.io.exr import read_stokes_exr

__all__ = ["detect", "is_real", "read", "measurement_to_camera", "world_basis_angle", "EXR_DIR"]

EXR_DIR = "exr"


def is_real(root: Path) -> bool:
    """True when ``root`` holds NeSpoF's real layout (``poses_bounds.npy`` and ``exr/``)."""
    root = Path(root)
    return (root / POSES_BOUNDS).is_file() and (root / EXR_DIR).is_dir()


def detect(root: Path) -> bool:
    """True for NeSpoF's real layout, or its synthetic one (``transforms_train.json`` next to
    numeric wavelength folders)."""
    root = Path(root)
    if is_real(root):
        return True
    if (root / "transforms.json").is_file() or not any(root.glob("transforms_*.json")):
        return False
    return any(p.is_dir() and p.name.replace(".", "", 1).isdigit() for p in root.iterdir())


def _camera_directions(view_width: int, view_height: int, intr: Intrinsics) -> torch.Tensor:
    """``(H, W, 3)`` float64 pixel viewing directions in OpenGL camera coordinates."""
    return pixel_directions(
        torch.eye(4, dtype=torch.float64), view_width, view_height, intr.fov_x(view_width), intr
    )


def measurement_to_camera(stokes: torch.Tensor, directions_cam: torch.Tensor) -> torch.Tensor:
    """NeSpoF measurement-basis Stokes → Mitsuba camera frame (module docstring).

    Args:
        stokes: ``(H, W, C, 4)`` in NeSpoF's basis (x, y of the Duff frame of the viewing
            direction v, AoLP from x towards y).
        directions_cam: ``(H, W, 3)`` viewing directions v in OpenGL camera coordinates.

    Returns:
        ``(H, W, C, 4)`` in each pixel's Mitsuba camera frame (z = −v, x = v × up).
    """
    v = directions_cam.to(torch.float64)
    duff = duff_frame(v)  # columns x_D, y_D, z = v
    # The same x axis with z along the propagation −v: (x_D, −y_D, −v), right-handed.
    light = frame_from_columns(duff[..., 0], -duff[..., 1], -v)
    mitsuba = camera_frame(v, torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64).expand_as(v))
    flipped = stokes.to(torch.float64) * torch.tensor([1.0, 1.0, -1.0, -1.0], dtype=torch.float64)
    out = rotate_stokes(flipped, light[:, :, None], mitsuba[:, :, None])
    return out.to(stokes.dtype)


def world_basis_angle(c2w: torch.Tensor, directions_cam: torch.Tensor) -> torch.Tensor:
    """``(...)`` radians by which NeSpoF's ``meas2tgt`` turns each pixel's Stokes frame: from
    its measurement x (the camera's Duff x of v, carried to the world) to its world x (the Duff
    x of the world viewing direction), counter-clockwise about v (the direction NeSpoF calls
    forward), with the sign taken from the WORLD direction. (NeSpoF takes the sign from v in
    camera coordinates, which is the world's only where v_cam · v_world > 0.)"""
    rot = torch.as_tensor(c2w, dtype=torch.float64)[:3, :3]
    v_cam = directions_cam.to(torch.float64)
    x_meas = duff_frame(v_cam)[..., 0] @ rot.T
    v_world = v_cam @ rot.T
    x_world = duff_frame(v_world)[..., 0]
    cos = (x_meas * x_world).sum(-1)
    sin = (torch.linalg.cross(x_meas, x_world) * v_world).sum(-1)
    return torch.atan2(sin, cos)


def _view_folders(root: Path, count: int) -> list[Path]:
    exr = root / EXR_DIR
    views = sorted(p for p in exr.iterdir() if p.is_dir())
    if len(views) != count:
        raise ValueError(f"{exr}: {len(views)} view folders, but {POSES_BOUNDS} has {count} poses")
    return views


def _bands(folder: Path) -> list[tuple[float, Path]]:
    files = []
    for p in folder.glob("*.exr"):
        try:
            files.append((float(p.stem), p))
        except ValueError:
            raise ValueError(f"{p}: NeSpoF names each EXR by its wavelength in nm") from None
    if not files:
        raise ValueError(f"{folder}: no <wavelength>.exr files")
    files.sort()
    check_wavelengths_nm([w for w, _ in files], f"{folder}: wavelengths")
    return files


def read(
    root: Path,
    *,
    channels: list[str] | None = None,
    load_images: bool = True,
    scene_bbox: Any = None,
    scale_factor: float = 1.0,
    dtype: torch.dtype = torch.float32,
    **options: Any,
) -> PolarDataset:
    """Read a NeSpoF dataset folder, real or synthetic (module docstring).

    Args:
        root: the dataset folder.
        channels: wavelength channels to keep, in order (default all); the synthetic layout
            passes it, and ``options`` (``image_key``, ``raw_pattern``), to ``nesp.read``.
        load_images: read the images (False: cameras only).
        scene_bbox: ``(2, 3)`` world box; default the export record's, else the views' frusta
            between their near and far bounds.
        scale_factor: NeSpoF's ``scale_factor``: the stored values are multiplied by it.
        dtype: dtype of the Stokes images.
    """
    root = Path(root)
    if not is_real(root):
        return nesp.read(
            root,
            channels=channels,
            load_images=load_images,
            scene_bbox=scene_bbox,
            dtype=dtype,
            **options,
        )
    if options:
        raise ValueError(f"format 'nespof' (real layout): unknown options {sorted(options)}")
    source = root / POSES_BOUNDS
    poses = read_poses_bounds(source)
    folders = _view_folders(root, len(poses))
    record = read_export_record(root, "nespof") or {}
    all_bands = [w for w, _ in _bands(folders[0])]
    names = [band_name(w) for w in all_bands]
    wanted = names if channels is None else list(channels)
    missing = [c for c in wanted if c not in names]
    if missing:
        raise ValueError(f"{folders[0]}: channels {missing} not among its wavelengths {names}")
    pick = [names.index(c) for c in wanted]
    views: list[View] = []
    for i, folder in enumerate(folders):
        files = _bands(folder)
        if [w for w, _ in files] != all_bands:
            raise ValueError(
                f"{folder}: wavelengths {[band_name(w) for w, _ in files]}, view "
                f"{folders[0].name!r} has {names}"
            )
        files = [files[k] for k in pick]
        h, w, f = (float(x) for x in poses.hwf[i])
        height, width = int(h), int(w)
        intr = Intrinsics(f, f, 0.5 * width, 0.5 * height)
        stokes = mask = None
        if load_images:
            images = []
            for _, path in files:
                image = read_stokes_exr(path, [""])
                if image.shape[:2] != (height, width):
                    raise ValueError(
                        f"{path}: image is {image.shape[1]}x{image.shape[0]} pixels, {source} "
                        f"row {i} (hwf) says width {width}, height {height}"
                    )
                images.append(image[:, :, 0])
            measured = torch.from_numpy(np.stack(images, axis=2)).to(torch.float64) * scale_factor
            stokes = measurement_to_camera(measured, _camera_directions(width, height, intr))
            stokes = stokes.to(dtype)
        views.append(
            View(
                folder.name,
                poses.c2w[i].clone(),
                width,
                height,
                intr.fov_x(width),
                stokes,
                intr,
                mask,
            )
        )
    if scene_bbox is None:
        scene_bbox = record.get("scene_bbox")
    if scene_bbox is None:
        scene_bbox = frustum_bbox(poses.c2w, poses.hwf, poses.bounds)
        if scene_bbox is None:
            raise ValueError(f"{source}: no view has near < far bounds; pass scene_bbox")
    meta = {
        "format": "nespof",
        "layout": "nespof_real",
        "stokes_frame": "mitsuba_camera",
        "bounds": poses.bounds.tolist(),
        "scale_factor": scale_factor,
        "nespof_world_scale": 1.0 / (0.75 * float(poses.bounds.min()))
        if poses.bounds.min() > 0
        else math.nan,
    }
    bands = [all_bands[k] for k in pick]
    return make_dataset(root, views, wanted, scene_bbox, meta, wavelengths_nm=bands)


class NespofReader(Reader):
    class Options(nesp.NespReader.Options):
        # the real layout: the stored values are multiplied by it (NeSpoF's scale_factor); the
        # synthetic layout takes the transforms-JSON options (image_key, ...) instead
        scale_factor: float = 1.0

    name = "nespof"
    detect, read = staticmethod(detect), staticmethod(read)
