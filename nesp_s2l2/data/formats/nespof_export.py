"""A spectral dataset of ours → NeSpoF's real layout (``poses_bounds.npy``, ``exr/<view>/<λ>.exr``).

Written on its own terms, not through :mod:`nesp_s2l2.data.formats.nespof`:

- ``poses_bounds.npy`` as LLFF writes it (:mod:`nesp_s2l2.data.formats.llff_export`), the
  world as it is (NeSpoF rescales and recentres it itself);
- each view's Stokes go from Mitsuba's camera frame into NeSpoF's measurement basis the way
  NeSpoF's ``utils/stokes_basis_rotate.py`` (after Mitsuba's ``rotate_stokes_basis``) turns a
  basis: the angle θ from the current x (Mitsuba's, ``v × up``) to the target x (the Duff x of
  the viewing direction v, ``coordinate_system(v)``), negative where
  ``forward · (current × target) < 0`` with forward = the propagation direction −v, applied
  as Mitsuba's ``rotator(θ)``; then the basis y of ``coordinate_system(v)`` points against the
  one of a frame propagating along −v, so s2 and s3 change sign;
- channels ``s0, s1, s2, s3`` (float32), one file per wavelength band.

NeSpoF holds one colour per file named by its wavelength, so the dataset must be spectral
(channels named by nm, :mod:`nesp_s2l2.data.spectral`); square pixels, a centred principal
point and no distortion, as LLFF's hwf column can hold nothing else.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from nesp_s2l2.data.formats.common import all_views, write_export_record
from nesp_s2l2.data.formats.llff_export import depth_range, hwf_focal, poses_bounds_row
from nesp_s2l2.data.rays import pixel_directions
from nesp_s2l2.data.spectral import band_name
from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.frames import duff_frame
from nesp_s2l2.io.atomic import atomic_path
from nesp_s2l2.io.exr import write_exr_channels

__all__ = ["export", "camera_to_measurement"]


def camera_to_measurement(stokes: np.ndarray, directions_cam: np.ndarray) -> np.ndarray:
    """``(H, W, C, 4)`` Mitsuba camera-frame Stokes → NeSpoF's measurement basis, for pixel
    viewing directions ``(H, W, 3)`` in OpenGL camera coordinates (module docstring)."""
    v = directions_cam / np.linalg.norm(directions_cam, axis=-1, keepdims=True)
    up = np.array([0.0, 1.0, 0.0])
    current = np.cross(v, up)
    current /= np.linalg.norm(current, axis=-1, keepdims=True)
    target = duff_frame(torch.from_numpy(v)).numpy()[..., 0]
    cos = np.clip((current * target).sum(-1), -1.0, 1.0)
    theta = np.arccos(cos)
    forward = -v
    theta = np.where((forward * np.cross(current, target)).sum(-1) < 0, -theta, theta)
    c, s = np.cos(2 * theta)[..., None], np.sin(2 * theta)[..., None]
    s0, s1, s2, s3 = (stokes[..., k] for k in range(4))
    r1 = c * s1 + s * s2
    r2 = -s * s1 + c * s2
    return np.stack([s0, r1, -r2, -s3], axis=-1)


def export(dataset: PolarDataset, out: Path) -> None:
    """Write ``dataset`` (every split, in split order) to ``out`` in NeSpoF's real layout."""
    out = Path(out)
    if dataset.wavelengths_nm is None:
        raise ValueError(
            f"{dataset.root}: NeSpoF stores one EXR per wavelength; channels {dataset.channels} "
            "are not wavelengths (render with render.spectral)"
        )
    views = all_views(dataset)
    if not views:
        raise ValueError(f"{dataset.root}: no views to export")
    box = dataset.scene_bbox.to(torch.float64).numpy()
    rows, names = [], []
    for i, view in enumerate(tqdm(views, desc="nespof export", unit="view", leave=False)):
        if view.stokes is None:
            raise ValueError(f"view {view.name!r}: has no Stokes image to export")
        focal = hwf_focal(view, "LLFF's hwf")
        c2w = torch.as_tensor(view.c2w, dtype=torch.float64)
        hwf = (float(view.height), float(view.width), focal)
        rows.append(poses_bounds_row(c2w, 1.0, hwf, depth_range(c2w.numpy(), box)))
        d_cam = pixel_directions(
            torch.eye(4, dtype=torch.float64),
            view.width,
            view.height,
            view.fov_x,
            view.camera_intrinsics(),
        ).numpy()
        stokes = torch.as_tensor(view.stokes).to(torch.float64).numpy()
        measured = camera_to_measurement(stokes, d_cam)
        name = f"{i:03d}"
        folder = out / "exr" / name
        folder.mkdir(parents=True, exist_ok=True)
        for ci, wave in enumerate(dataset.wavelengths_nm):
            write_exr_channels(
                folder / f"{band_name(wave)}.exr",
                {f"s{k}": measured[:, :, ci, k] for k in range(4)},
            )
        names.append(name)
    with atomic_path(out / "poses_bounds.npy") as tmp, open(tmp, "wb") as f:
        np.save(f, np.stack(rows))
    write_export_record(out, dataset, "nespof", names, scene_bbox=box)
