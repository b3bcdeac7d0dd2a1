"""Folders of per-polarizer-angle images (format ``angles``): a real capture as a camera behind
a linear polarizer records it, one picture per polarizer angle and view.

Layouts (the first found):

- ``I-<angle>/<view>.<ext>``: one folder per polarizer angle in degrees (``I-00``, ``I-45``,
  ``I-90``, ``I-135``, as in PIR-VPR's captures; any other angles too); ``I-sum`` and every
  other folder are ignored;
- ``<view>_<angle>.<ext>`` in the folder itself (``000_0.png``, ``000_60.png``, …).

Files: 8/16-bit PNG, TIFF or JPEG (grey or colour; an alpha channel is dropped), or float
OpenEXR (channels R, G, B, or Y, or one channel) / ``.npy`` (``(H, W)`` or ``(H, W, C)``). Every
image of the folder has one size and one channel count (R, G, B or ``mono``).

Follows PIR-VPR (github.com/qiuyuenheng/polarimetric-implicit-3D-reconstruction at b8af113),
``mvss-stage23/code/datasets/PIR.py`` ``SceneDataset.__init__`` (``data_category == 'PIR'``)
with ``utils/rend_util.py`` (``load_polar_rgb``, ``load_mask``, ``load_K_Rt_from_P``):

- **Stokes.** PIR-VPR reads ``I-00 … I-135`` as values in [0, 1] (``skimage.img_as_float32``;
  its ``* 2 − 1`` is undone by its ``/ 2 + 0.5``) and takes s0 = (I0 + I45 + I90 + I135) / 2,
  s1 = I0 − I90, s2 = I45 − I135. This reader fits Malus's law
  I(θ) = ½ (s0 + s1 cos 2θ + s2 sin 2θ) per pixel and colour by least squares to any three or
  more polarizer angles distinct modulo 180° (:func:`fit_matrix`); for 0°, 45°, 90°, 135° the
  fit is PIR-VPR's formulas exactly. Our scale (a pixel behind a polarizer records
  ½ (s0 + …), s0 of the files' [0, 1] range; PANDORA's and polanalyser's), s3 never observed;
- **response.** PIR-VPR treats its 8-bit JPEGs as linear. Integer files are tone-coded here:
  the option ``response`` (``srgb``, default; ``linear``; ``gamma:<γ>``, linear = code^γ) is
  inverted on code / (2^bits − 1) before the fit; float files (EXR, ``.npy``) are linear
  whatever ``response`` says. A code at the maximum (2^bits − 1) is saturated: that colour's
  s0..s2 are unobserved at that pixel, as are non-finite float values;
- **angle sense** (option ``angle_sense``): ``up`` (default) reads a file's polarizer angle θ
  from image right towards image UP, the angle from x towards y of our camera frame (as the
  DoFP sensors of :mod:`nesp_s2l2.data.dofp`); ``down`` counts towards image DOWN (image
  coordinates), read as −θ, i.e. s2 → −s2. PIR-VPR's code does not say which its captures use;
  on its wwbottle capture ``up`` is settled by a physical cue, the tilt of the AoLP of light
  off the table (:mod:`nesp_s2l2.experiments.angle_sense`, docs/formats.md);
- **cameras**, the first found: an IDR ``cameras*.npz`` (``cameras_new.npz``, PIR-VPR's
  default, then ``cameras.npz``, ``cameras_sphere.npz``, else the only ``cameras*.npz``):
  ``P = world_mat_i @ scale_mat_i`` (``normalize``, default: IDR's unit-sphere world, as
  PIR-VPR; else ``world_mat_i`` alone) with i the view's position in name order, as PIR-VPR
  pairs ``world_mat_%d`` with its sorted image list; K and the OpenCV camera-to-world by
  :func:`~nesp_s2l2.data.formats.common.decompose_projection` (IDR's ``load_K_Rt_from_P``),
  each view its own K; the npz must hold as many cameras as there are views. Else a
  ``transforms.json`` (:mod:`nesp_s2l2.data.transforms`: each frame's ``file_path`` stem names
  its view). Else a COLMAP sparse model (``sparse/0``, ``sparse`` or ``colmap/sparse/0``, read by
  :func:`nesp_s2l2.data.colmap.read_model`): each image's stem names its view;
- **masks** (optional): ``masks/<view>.png`` or ``masks/<view>_<anything>.png`` (PIR-VPR's
  ``NNN_pseudo.png``), object where the luma is above ½ (``load_mask``: imageio's mode L,
  ``> .5``); kept as ``View.object_mask`` ``(H, W)``; ``mask_background`` marks the pixels
  outside them unobserved (as PANDORA's and NeRSP's readers);
- **AoLP maps** (optional): ``params/AoLP/<view>.<ext>`` (8/16-bit grey PNG, TIFF or JPEG;
  with ``params/AoLP/`` present every view needs one), the capture's own AoLP: PIR-VPR's
  ``PIR.py`` reads them with ``rend_util.load_aolp_as_rgb`` (``skimage.img_as_float32``, code
  / (2^bits − 1)) times π, an angle in [0, π], and ``model/loss.py``
  ``IDRLoss.get_aolp_render_loss`` compares them with ``remainder(½ atan2(s2, s1), π)`` of its
  Stokes (s1 = I0 − I90, s2 = I45 − I135): ½ atan2(I45 − I135, I0 − I90) mod π, counted in the
  files' own angle sense. Kept as ``View.reference_aolp`` ``(H, W)`` float32 radians in
  [0, π) in our camera frame: code / (2^bits − 1) · π for ``angle_sense`` ``up``, and
  (π − that) mod π for ``down`` (which reads s2 → −s2). The maps are not used to fit anything:
  they are a reference the held-out AoLP is scored against (:mod:`nesp_s2l2.eval.metrics`);
  ``params/DoLP/`` is not read;
- **pixels.** Our convention (centres at col + 0.5) with K's cx, cy as stored; PIR-VPR's rays
  go through integer pixel coordinates (``np.mgrid``), half a pixel from ours, as IDR's;
- ``downscale`` d: the linear images are box-filtered over d × d pixels (after the response
  is inverted, before the fit, which is linear), the image cropped to a multiple of d at its
  right and bottom, K divided by d; a saturated source pixel leaves its block unobserved, an
  object-mask block is object where at least half of it is, and an AoLP-map block's angle
  is that of the mean of its pixels' doubled-angle unit vectors (cos 2a, sin 2a) (an angle
  and the same angle + π are one AoLP, so raw angles cannot be averaged);
- splits: ``holdout`` (comma-separated view names) are the ``test`` views; else the
  ``nesp_export.json`` record's; else every ``holdout_every``-th view (0, 8, 16, …; 0: none).
"""

from __future__ import annotations

import dataclasses
import functools
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from pydantic import Field, field_validator

from nesp_s2l2.data.formats.common import (
    LLFF_HOLDOUT,
    Reader,
    ReaderOptions,
    box_through,
    decompose_projection,
    fov_x_of,
    idr_projection,
    intrinsics_from_K,
    load_npz,
    make_dataset,
    npz_array,
    read_export_record,
)
from nesp_s2l2.data.formats.nesp import estimate_scene_box, read_frames_json
from nesp_s2l2.data.rays import opencv_to_opengl
from nesp_s2l2.data.training_set import view_in_channels
from nesp_s2l2.data.transforms import (
    check_camera_pose,
    frame_intrinsics,
    frame_pose,
    frame_size,
)
from nesp_s2l2.data.types import MONO, STOKES_FRAME, Intrinsics, PolarDataset, View

__all__ = [
    "detect",
    "read",
    "fit_matrix",
    "parse_response",
    "linearize",
    "read_picture",
    "CHANNELS",
    "CODED_SUFFIXES",
    "FLOAT_SUFFIXES",
    "CAMERA_FILES",
    "COLMAP_DIRS",
    "AnglesReader",
]

CHANNELS = ["R", "G", "B"]
CODED_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff")  # integer codes, tone-coded
FLOAT_SUFFIXES = (".exr", ".npy")  # linear floats
_SUFFIXES = CODED_SUFFIXES + FLOAT_SUFFIXES
CAMERA_FILES = ("cameras_new.npz", "cameras.npz", "cameras_sphere.npz")  # preferred, in order
COLMAP_DIRS = ("sparse/0", "sparse", "colmap/sparse/0")
_ANGLE_DIR = re.compile(r"I-(\d+(?:\.\d+)?)")
_FLAT = re.compile(r"(.+)_(\d+(?:\.\d+)?)")
_RESPONSE = re.compile(r"srgb|linear|gamma:(.+)")
_LUMA = np.array([0.299, 0.587, 0.114])  # Pillow's mode L (PIR-VPR's imageio mode='L')


# ----------------------------------------------------------------------------- the layout
def _suffix_ok(path: Path) -> bool:
    return path.is_file() and not path.name.startswith(".") and path.suffix.lower() in _SUFFIXES


def _angle_folders(root: Path) -> dict[float, Path]:
    """Polarizer angle (degrees) → its ``I-<angle>`` folder; a one-line ValueError for two
    folders of one angle (``I-0`` and ``I-00``)."""
    found: dict[float, Path] = {}
    for path in sorted(root.iterdir()):
        match = _ANGLE_DIR.fullmatch(path.name)
        if match and path.is_dir():
            angle = float(match.group(1))
            if angle in found:
                raise ValueError(f"{path}: polarizer angle {angle:g}° is also {found[angle].name}")
            found[angle] = path
    return found


def _flat_files(root: Path) -> tuple[dict[float, dict[str, list[Path]]], dict[float, str]]:
    """(angle → view → the ``<view>_<angle>.<ext>`` files in ``root`` itself, angle → how
    the names spell it)."""
    found: dict[float, dict[str, list[Path]]] = {}
    spelled: dict[float, str] = {}
    for path in sorted(root.iterdir()):
        match = _FLAT.fullmatch(path.stem) if _suffix_ok(path) else None
        if match:
            angle = float(match.group(2))
            spelled.setdefault(angle, match.group(2))
            found.setdefault(angle, {}).setdefault(match.group(1), []).append(path)
    return found, spelled


def _layout(root: Path) -> tuple[str, dict[float, dict[str, list[Path]]], dict[float, str]]:
    """(layout name, angle → view → its files, angle → the file name that view's image at
    that angle has without its view and suffix, as ``I-00/{}`` or ``{}_0``): the
    ``I-<angle>`` folders when there are any, else the flat ``<view>_<angle>`` files."""
    folders = _angle_folders(root)
    if folders:
        files = {
            angle: _group(p for p in sorted(folder.iterdir()) if _suffix_ok(p))
            for angle, folder in folders.items()
        }
        return "I-<angle>/<view>", files, {a: f"{f.name}/{{}}" for a, f in folders.items()}
    found, spelled = _flat_files(root)
    return "<view>_<angle>", found, {a: f"{{}}_{t}" for a, t in spelled.items()}


def _group(paths: Any) -> dict[str, list[Path]]:
    out: dict[str, list[Path]] = {}
    for p in paths:
        out.setdefault(p.stem, []).append(p)
    return out


def _view_order(names: Sequence[str]) -> list[str]:
    """Numeric names in numeric order when every name is a number, else sorted as strings."""
    if all(n.isdigit() for n in names):
        return sorted(names, key=lambda n: (int(n), n))
    return sorted(names)


def _view_files(root: Path) -> tuple[str, list[float], list[str], dict[str, list[Path]]]:
    """(layout, angles in degrees ascending, view names in order, view → one file per angle);
    one-line errors naming the file for a missing or doubled image."""
    layout, files, pattern = _layout(root)
    if not files:
        raise FileNotFoundError(
            f"{root}: no I-<angle>/ folders nor <view>_<angle> images ({', '.join(_SUFFIXES)})"
        )
    angles = sorted(files)
    names = _view_order(sorted({v for per in files.values() for v in per}))
    out: dict[str, list[Path]] = {}
    for name in names:
        row = []
        for angle in angles:
            found = files[angle].get(name, [])
            if len(found) > 1:
                raise ValueError(
                    f"{found[0]}: view {name!r} has {len(found)} images at polarizer angle "
                    f"{angle:g}° ({', '.join(p.name for p in found)})"
                )
            if not found:
                have = next(files[a][name][0] for a in angles if name in files[a])
                where = root / (pattern[angle].format(name) + have.suffix)
                raise FileNotFoundError(
                    f"{where}: missing: view {name!r} has no image at polarizer angle "
                    f"{angle:g}° (it has {have.relative_to(root)})"
                )
            row.append(found[0])
        out[name] = row
    return layout, angles, names, out


def _camera_source(root: Path) -> tuple[str, Path] | None:
    """("idr", npz) | ("transforms", json) | ("colmap", model folder), the first found; None."""
    npz = sorted(p for p in root.glob("cameras*.npz") if p.is_file())
    preferred = [root / n for n in CAMERA_FILES if (root / n).is_file()]
    if preferred or len(npz) == 1:
        return "idr", (preferred or npz)[0]
    if npz:
        raise ValueError(
            f"{root}: several camera files ({', '.join(p.name for p in npz)}) and none of "
            f"{', '.join(CAMERA_FILES)}: keep one"
        )
    if (root / "transforms.json").is_file():
        return "transforms", root / "transforms.json"
    for sub in COLMAP_DIRS:
        folder = root / sub
        if any((folder / f"images{ext}").is_file() for ext in (".bin", ".txt")):
            return "colmap", folder
    return None


def detect(root: Path) -> bool:
    """``I-<angle>/`` folders of images, or ``<view>_<angle>`` images of two or more angles in
    the folder itself, next to cameras (``cameras*.npz``, ``transforms.json`` or a COLMAP
    model)."""
    try:
        layout, files, _ = _layout(root)
    except (OSError, ValueError):
        return False
    if not files or (not layout.startswith("I-") and len(files) < 2):
        return False
    return (
        any(p.is_file() for p in root.glob("cameras*.npz"))
        or (root / "transforms.json").is_file()
        or any(
            (root / sub / f"images{ext}").is_file()
            for sub in COLMAP_DIRS
            for ext in (".bin", ".txt")
        )
    )


# ----------------------------------------------------------------------------- the physics
def fit_matrix(angles_deg: Sequence[float], angle_sense: str = "up") -> np.ndarray:
    """``(3, K)`` least-squares inverse of Malus's law at the K polarizer angles: (s0, s1, s2)
    = M @ (I(θ_1), …, I(θ_K)) for I(θ) = ½ (s0 + s1 cos 2θ + s2 sin 2θ), θ counted from image
    right towards image up (``angle_sense="up"``) or towards image down (``"down"``: θ → −θ).
    A one-line ValueError with fewer than 3 angles distinct modulo 180°."""
    angles = np.asarray(angles_deg, dtype=np.float64)
    distinct = sorted({round(float(a) % 180.0, 9) % 180.0 for a in angles})
    if len(distinct) < 3:
        raise ValueError(
            f"polarizer angles {[float(a) for a in angles]}: a linear-Stokes fit needs at least "
            f"3 angles distinct modulo 180°, got {len(distinct)}"
        )
    if angle_sense not in ("up", "down"):
        raise ValueError(f"angle_sense: expected 'up' or 'down', got {angle_sense!r}")
    theta = np.radians(angles) * (1.0 if angle_sense == "up" else -1.0)
    design = 0.5 * np.stack([np.ones_like(theta), np.cos(2 * theta), np.sin(2 * theta)], axis=1)
    return np.linalg.pinv(design)


def parse_response(text: str) -> tuple[str, float]:
    """``"srgb"`` → ("srgb", 0), ``"linear"`` → ("gamma", 1), ``"gamma:<γ>"`` → ("gamma", γ);
    a one-line ValueError otherwise (γ must be a finite number > 0)."""
    match = _RESPONSE.fullmatch(str(text))
    if match is None:
        raise ValueError(f"response must be srgb, linear or gamma:<γ>, got {text!r}")
    if text == "srgb":
        return "srgb", 0.0
    if text == "linear":
        return "gamma", 1.0
    try:
        gamma = float(match.group(1))
    except ValueError:
        gamma = float("nan")
    if not (np.isfinite(gamma) and gamma > 0):
        raise ValueError(f"response {text!r}: γ must be a finite number > 0")
    return "gamma", gamma


def linearize(code: np.ndarray, response: str) -> np.ndarray:
    """Linear values of tone-coded values ``code`` in [0, 1] (any shape): the inverse of the
    sRGB curve (IEC 61966-2-1), or code^γ."""
    kind, gamma = parse_response(response)
    if kind == "srgb":
        return np.where(code <= 0.04045, code / 12.92, ((code + 0.055) / 1.055) ** 2.4)
    return code if gamma == 1.0 else code**gamma


# ----------------------------------------------------------------------------- the files
def _colour_16bit(path: Path) -> bool:
    """Whether ``path`` is a 16-bit colour PNG or TIFF (from its header), which Pillow,
    imageio's reader, decodes to 8 bits."""
    suffix = path.suffix.lower()
    if suffix == ".png":
        with open(path, "rb") as f:
            head = f.read(26)
        is_png = len(head) == 26 and head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
        return is_png and head[24] == 16 and head[25] in (2, 4, 6)  # RGB, grey + alpha, RGBA
    if suffix in (".tif", ".tiff"):
        from PIL import Image

        try:
            with Image.open(path) as im:
                bits = im.tag_v2.get(258, (8,))  # BitsPerSample, per sample
                samples = int(im.tag_v2.get(277, 1))  # SamplesPerPixel
        except Exception:  # Pillow raises several types for unreadable files
            return False
        bits = bits if isinstance(bits, tuple) else (bits,)
        return samples > 1 and max(bits) == 16
    return False


def _read_colour_16bit(path: Path) -> np.ndarray:
    """A 16-bit colour PNG or TIFF through OpenCV (``IMREAD_UNCHANGED``: B, G, R[, A])."""
    try:
        import cv2
    except ImportError:
        raise ImportError(
            f"{path}: a 16-bit colour image needs OpenCV (pip install 'nesp_s2l2[dofp]'), "
            "which is not installed; Pillow would read it as 8 bits"
        ) from None
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"{path}: not a readable image (OpenCV)")
    if image.ndim == 3:
        image = image[..., [2, 1, 0]] if image.shape[2] >= 3 else image[..., :1]
    return image


def read_picture(path: Path) -> np.ndarray:
    """``(H, W, C)`` (C = 1 or 3) as stored: uint8 / uint16 codes or float32. PNG, TIFF, JPEG
    through imageio's Pillow reader (16-bit colour PNG and TIFF through OpenCV), EXR through
    :func:`nesp_s2l2.io.exr.read_exr_channels`; one-line errors naming the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not found")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            image = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: not a readable .npy file ({exc})") from None
    elif suffix == ".exr":
        from nesp_s2l2.io.exr import read_exr_channels

        chans = read_exr_channels(path)
        if {"R", "G", "B"} <= set(chans):
            image = np.stack([chans[c] for c in CHANNELS], axis=-1)
        elif "Y" in chans or len(chans) == 1:
            image = chans["Y"] if "Y" in chans else next(iter(chans.values()))
        else:
            raise ValueError(f"{path}: EXR channels {sorted(chans)}: expected R, G, B or Y")
    elif _colour_16bit(path):
        image = _read_colour_16bit(path)
    else:
        import imageio.v3 as iio

        try:
            image = np.asarray(iio.imread(path, plugin="pillow"))
        except Exception as exc:  # imageio raises several types for unreadable files
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"{path}: not a readable image ({text})") from None
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[2] not in (1, 2, 3, 4):
        raise ValueError(f"{path}: expected a grey or colour image (H, W[, C]), got {image.shape}")
    image = image[:, :, :1] if image.shape[2] == 2 else image[:, :, :3]  # alpha dropped
    if image.dtype.kind == "f":
        return image.astype(np.float32, copy=False)
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"{path}: expected 8/16-bit integers or floats, got {image.dtype}")
    return image


def _picture_size(path: Path) -> tuple[int, int]:
    """(width, height) of an image file without decoding it where the format allows."""
    suffix = path.suffix.lower()
    if suffix == ".npy":
        shape = np.load(path, mmap_mode="r", allow_pickle=False).shape
    elif suffix == ".exr":
        shape = read_picture(path).shape
    else:
        import imageio.v3 as iio

        try:
            shape = iio.improps(path, plugin="pillow").shape
        except Exception as exc:  # imageio raises several types for unreadable files
            raise ValueError(f"{path}: not a readable image ({exc})") from None
    return int(shape[1]), int(shape[0])


def _linear_picture(path: Path, response: str) -> tuple[np.ndarray, np.ndarray]:
    """(linear values ``(H, W, C)`` float32, unobserved ``(H, W, C)`` bool: saturated codes,
    non-finite floats) of an image file."""
    raw = read_picture(path)
    if raw.dtype.kind == "f":
        bad = ~np.isfinite(raw)
        return np.where(bad, np.float32(0.0), raw), bad
    top = np.iinfo(raw.dtype).max
    return _code_table(top, response)[raw], raw == top


@functools.lru_cache(maxsize=8)
def _code_table(top: int, response: str) -> np.ndarray:
    """``(top + 1,)`` float32: the linear value of each integer code (a look-up table, exact
    and much faster than the curve per pixel)."""
    return linearize(np.arange(top + 1, dtype=np.float64) / top, response).astype(np.float32)


def _box(image: np.ndarray, d: int) -> np.ndarray:
    """Mean over d × d blocks of ``(H, W, …)``, cropped to a multiple of d."""
    if d == 1:
        return image
    h, w = image.shape[0] // d, image.shape[1] // d
    blocks = image[: h * d, : w * d].reshape(h, d, w, d, *image.shape[2:])
    return blocks.mean(axis=(1, 3), dtype=np.float64)


def _object_mask(root: Path, name: str, size: tuple[int, int]) -> np.ndarray | None:
    """``(H, W)`` bool object mask of view ``name`` from ``masks/`` (None without the
    folder); a one-line error naming the file when missing, doubled or of another size."""
    folder = root / "masks"
    if not folder.is_dir():
        return None
    found = sorted(
        p
        for p in folder.iterdir()
        if p.is_file()
        and p.suffix.lower() in CODED_SUFFIXES
        and (p.stem == name or p.stem.startswith(f"{name}_"))
    )
    if len(found) != 1:
        what = (
            "no mask" if not found else f"{len(found)} masks ({', '.join(p.name for p in found)})"
        )
        raise FileNotFoundError(f"{folder / name}.png: {what} for view {name!r} in masks/")
    raw = read_picture(found[0])
    top = 1.0 if raw.dtype.kind == "f" else float(np.iinfo(raw.dtype).max)
    grey = raw[:, :, 0] if raw.shape[2] == 1 else raw.astype(np.float64) @ _LUMA
    if (grey.shape[1], grey.shape[0]) != size:
        raise ValueError(
            f"{found[0]}: mask is {grey.shape[1]}x{grey.shape[0]} pixels, its images "
            f"{size[0]}x{size[1]}"
        )
    return grey / top > 0.5


def _reference_aolp(
    root: Path, name: str, size: tuple[int, int], d: int, angle_sense: str
) -> np.ndarray | None:
    """``(h, w)`` float32 AoLP of view ``name`` from ``params/AoLP/`` in radians in [0, π) of
    our camera frame, box-filtered over d × d pixels (module docstring; None without the
    folder); a one-line error naming the file when missing, doubled, colour or of another
    size."""
    folder = root / "params" / "AoLP"
    if not folder.is_dir():
        return None
    found = sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and p.suffix.lower() in CODED_SUFFIXES and p.stem == name
    )
    if len(found) != 1:
        what = "no map" if not found else f"{len(found)} maps ({', '.join(p.name for p in found)})"
        raise FileNotFoundError(f"{folder / name}.jpg: {what} for view {name!r} in params/AoLP/")
    raw = read_picture(found[0])
    if (raw.shape[1], raw.shape[0]) != size:
        raise ValueError(
            f"{found[0]}: AoLP map is {raw.shape[1]}x{raw.shape[0]} pixels, its images "
            f"{size[0]}x{size[1]}"
        )
    if raw.shape[2] > 1 and not (raw == raw[:, :, :1]).all():
        raise ValueError(f"{found[0]}: AoLP map has colour, expected grey (value / max · π)")
    top = 1.0 if raw.dtype.kind == "f" else float(np.iinfo(raw.dtype).max)
    angle = raw[:, :, 0].astype(np.float64) / top * np.pi  # the file's sense, in [0, π]
    sign = 1.0 if angle_sense == "up" else -1.0  # down: s2 → −s2, the angle → −angle
    if d > 1:  # the mean of the doubled-angle unit vectors of each block
        cos2, sin2 = _box(np.cos(2 * angle), d), _box(sign * np.sin(2 * angle), d)
        angle = 0.5 * np.arctan2(sin2, cos2)
    else:
        angle = sign * angle
    out = np.mod(angle, np.pi).astype(np.float32)
    out[out >= np.float32(np.pi)] = 0.0  # π (in float32 rounding) is the same AoLP as 0
    return out


# ----------------------------------------------------------------------------- the cameras
# A camera source: view index, name and image size (w, h) → (OpenGL c2w (4, 4) float64,
# intrinsics of that image size).
CameraFn = Callable[[int, str, tuple[int, int]], tuple[torch.Tensor, Intrinsics]]


def _idr_cameras(
    path: Path, names: list[str], normalize: bool
) -> tuple[CameraFn, list[np.ndarray]]:
    arrays = load_npz(path)
    count = sum(1 for k in arrays if re.fullmatch(r"world_mat_\d+", k))
    if count != len(names):
        raise ValueError(
            f"{path}: {count} cameras (world_mat_*) for {len(names)} views: cameras pair with "
            "views by position (as PIR-VPR's loader), so every view needs its own"
        )
    scale_mats = [
        npz_array(arrays, f"scale_mat_{i}", path, (4, 4))
        if f"scale_mat_{i}" in arrays
        else np.eye(4)
        for i in range(len(names))
    ]

    def camera(i: int, name: str, size: tuple[int, int]) -> tuple[torch.Tensor, Intrinsics]:
        where = f"{path}: world_mat_{i} (view {name!r})"
        world_mat = npz_array(arrays, f"world_mat_{i}", path)
        if world_mat.shape not in ((3, 4), (4, 4)):
            raise ValueError(
                f"{path}: key 'world_mat_{i}' has shape {world_mat.shape}, expected (4, 4)"
            )
        K, c2w_cv = decompose_projection(idr_projection(world_mat, scale_mats[i], normalize), where)
        c2w = opencv_to_opengl(torch.from_numpy(c2w_cv))
        return check_camera_pose(c2w, where), intrinsics_from_K(K, where)

    return camera, scale_mats


def _transforms_cameras(path: Path, names: list[str]) -> tuple[CameraFn, dict[str, Any]]:
    doc = read_frames_json(path)
    frames: dict[str, dict[str, Any]] = {}
    for fr in doc["frames"]:
        stem = Path(str(fr.get("file_path", ""))).name
        stem = stem[: -len(Path(stem).suffix)] if Path(stem).suffix.lower() in _SUFFIXES else stem
        if stem in frames:
            raise ValueError(f"{path}: two frames name view {stem!r} (file_path stems)")
        frames[stem] = fr

    def camera(i: int, name: str, size: tuple[int, int]) -> tuple[torch.Tensor, Intrinsics]:
        if name not in frames:
            raise ValueError(f"{path}: no frame for view {name!r} (a file_path with stem {name})")
        fr = frames[name]
        given = frame_size(path, doc, fr)
        if given is not None and given != size:
            raise ValueError(
                f"{path}: frame {fr.get('file_path')!r} says {given[0]}x{given[1]} pixels, "
                f"its images are {size[0]}x{size[1]}"
            )
        intr, _ = frame_intrinsics(path, doc, fr, *size)
        return frame_pose(path, doc, fr), intr

    return camera, doc


def _colmap_cameras(folder: Path) -> CameraFn:
    from nesp_s2l2.data.colmap import read_model

    model = read_model(folder)
    by_stem = {Path(n).stem: cam for n, cam in model.cameras.items()}

    def camera(i: int, name: str, size: tuple[int, int]) -> tuple[torch.Tensor, Intrinsics]:
        if name not in by_stem:
            raise ValueError(f"{folder}: the COLMAP model has no registered image of view {name!r}")
        cam = by_stem[name]
        if (cam.width, cam.height) != size:
            raise ValueError(
                f"{folder}: view {name!r}'s COLMAP camera is {cam.width}x{cam.height} pixels, "
                f"its images {size[0]}x{size[1]}"
            )
        c2w = torch.from_numpy(np.asarray(cam.c2w, np.float64))
        return check_camera_pose(c2w, f"{folder}: view {name!r}"), cam.intrinsics

    return camera


def _scaled(intr: Intrinsics, d: int) -> Intrinsics:
    """Intrinsics of the image box-filtered d times (pixel centres at +0.5: u' = u / d)."""
    if d == 1:
        return intr
    return dataclasses.replace(
        intr, fl_x=intr.fl_x / d, fl_y=intr.fl_y / d, cx=intr.cx / d, cy=intr.cy / d
    )


# ----------------------------------------------------------------------------- reading
def _view_stokes(
    files: list[Path],
    fit: np.ndarray,
    response: str,
    d: int,
    scale: float,
    size: tuple[int, int] | None,
    dtype: torch.dtype,
) -> tuple[torch.Tensor, np.ndarray, tuple[int, int]]:
    """(Stokes ``(h, w, C, 4)`` with s3 = 0, unobserved ``(h, w, C)``, full size (W, H)) of one
    view: its K linear images, box-filtered, in float32 (one view's only), each Stokes component
    their sum weighted by a row of ``fit``."""
    linear: list[np.ndarray] = []
    unobserved: np.ndarray | None = None
    for path in files:
        image, bad = _linear_picture(path, response)
        here = (image.shape[1], image.shape[0])
        size = size or here
        if here != size:
            raise ValueError(
                f"{path}: image is {here[0]}x{here[1]} pixels, the folder's {size[0]}x{size[1]}"
            )
        if linear and image.shape[2] != linear[0].shape[2]:
            raise ValueError(
                f"{path}: {image.shape[2]} channels, the view's other images {linear[0].shape[2]}"
            )
        linear.append(_box(image, d).astype(np.float32, copy=False))
        bad = _box(bad, d) > 0 if d > 1 else bad
        unobserved = bad if unobserved is None else unobserved | bad
    assert unobserved is not None and size is not None
    out = np.zeros((*linear[0].shape, 4), np.float32)
    for j in range(3):
        component = np.zeros(linear[0].shape, np.float32)
        for weight, image in zip(fit[j] * scale, linear, strict=True):
            component += np.float32(weight) * image
        out[..., j] = component
    return torch.from_numpy(out).to(dtype), unobserved, size


def read(
    root: Path,
    *,
    channels: list[str] | None = None,
    load_images: bool = True,
    scene_bbox: Any = None,
    dtype: torch.dtype = torch.float32,
    response: str = "srgb",
    angle_sense: str = "up",
    holdout_every: int = LLFF_HOLDOUT,
    holdout: str | None = None,
    mask_background: bool = False,
    downscale: int = 1,
    normalize: bool = True,
) -> PolarDataset:
    """Read an angles folder (module docstring; the options: :class:`AnglesReader`)."""
    root = Path(root)
    layout, angles, names, files = _view_files(root)
    fit = fit_matrix(angles, angle_sense)
    parse_response(response)
    source = _camera_source(root)
    if source is None:
        raise FileNotFoundError(
            f"{root}: no cameras: an IDR cameras*.npz, a transforms.json or a COLMAP model "
            f"({', '.join(COLMAP_DIRS)})"
        )
    kind, cam_path = source
    record = read_export_record(root, "angles") or {}
    scale = float(record.get("stokes_scale", 1.0))
    scale_mats: list[np.ndarray] = []
    doc: dict[str, Any] = {}
    if kind == "idr":
        camera, scale_mats = _idr_cameras(cam_path, names, normalize)
    elif kind == "transforms":
        camera, doc = _transforms_cameras(cam_path, names)
    else:
        camera = _colmap_cameras(cam_path)
    d = int(downscale)
    size: tuple[int, int] | None = None
    found_channels: list[str] | None = None
    views: list[View] = []
    for i, name in enumerate(names):
        stokes = mask = object_mask = reference_aolp = None
        if load_images:
            stokes, unobserved, size = _view_stokes(
                files[name], fit, response, d, scale, size, dtype
            )
            view_channels = CHANNELS if stokes.shape[2] == 3 else [MONO]
            if found_channels is None:
                found_channels = view_channels
            elif view_channels != found_channels:
                raise ValueError(
                    f"{files[name][0]}: channels {view_channels}, the folder's {found_channels}"
                )
        else:
            here = _picture_size(files[name][0])
            if size is not None and here != size:
                raise ValueError(
                    f"{files[name][0]}: image is {here[0]}x{here[1]} pixels, the folder's "
                    f"{size[0]}x{size[1]}"
                )
            size = here
        if d > min(size):
            raise ValueError(
                f"{files[name][0]}: downscale {d} is more than the image's {size[0]}x{size[1]} "
                "pixels"
            )
        c2w, intr = camera(i, name, size)
        width, height = size[0] // d, size[1] // d
        if load_images:
            full = _object_mask(root, name, size)
            observed = np.ones((height, width), bool)
            if full is not None:
                obj = _box(full, d) >= 0.5 if d > 1 else full
                object_mask = torch.from_numpy(np.ascontiguousarray(obj))
                if mask_background:
                    observed = obj
            elif mask_background:
                raise FileNotFoundError(f"{root / 'masks'}: mask_background needs masks/")
            mask_np = np.zeros(tuple(stokes.shape), bool)
            mask_np[..., :3] = (observed[:, :, None] & ~unobserved)[..., None]
            mask = torch.from_numpy(mask_np)
            ref = _reference_aolp(root, name, size, d, angle_sense)
            reference_aolp = None if ref is None else torch.from_numpy(ref)
        intr = _scaled(intr, d)
        view = View(
            name,
            c2w,
            width,
            height,
            fov_x_of(intr, width),
            stokes,
            intr,
            mask,
            object_mask,
            reference_aolp,
        )
        views.append(view_in_channels(view, found_channels or CHANNELS, channels, str(root)))
    if scene_bbox is None:
        if "scene_bbox" in record:
            scene_bbox = record["scene_bbox"]
        elif kind == "idr":
            scene_bbox = [[-1.0] * 3, [1.0] * 3]  # IDR: the unit sphere
        elif "scene_bbox" in doc:
            scene_bbox = doc["scene_bbox"]
        else:
            scene_bbox = estimate_scene_box([v.c2w for v in views])
        if kind == "idr" and not normalize:
            scene_bbox = box_through(scene_bbox, scale_mats[0])
    meta: dict[str, Any] = {
        "format": "angles",
        "layout": layout,
        "stokes_frame": STOKES_FRAME,
        "angles_deg": angles,
        "response": response,
        "angle_sense": angle_sense,
        "cameras": str(cam_path.relative_to(root)),
    }
    if kind == "idr" and normalize:
        meta["world_from_format"] = scale_mats[0].tolist()
        if "scene_bbox" not in record:  # the box stands for IDR's unit sphere
            meta["scene_ball"] = {"centre": [0.0, 0.0, 0.0], "radius": 1.0}
    wanted = list(channels or found_channels or CHANNELS)
    split_names = None if holdout is None else [n.strip() for n in holdout.split(",") if n.strip()]
    return make_dataset(
        root, views, wanted, scene_bbox, meta, holdout_every=holdout_every, holdout=split_names
    )


class AnglesReader(Reader):
    class Options(ReaderOptions):
        response: str = "srgb"  # integer files' tone curve: srgb, linear or gamma:<γ>
        angle_sense: Literal["up", "down"] = "up"  # angles from image right towards up/down
        holdout_every: int = Field(LLFF_HOLDOUT, ge=0)  # every n-th view is test (0: none)
        holdout: str | None = None  # comma-separated test views (replaces holdout_every)
        mask_background: bool = False  # pixels outside masks/ unobserved
        downscale: int = Field(1, ge=1)  # box filter over d x d pixels, in linear space
        normalize: bool = True  # IDR cameras: the unit-sphere world (False: world_mat's)

        @field_validator("response")
        @classmethod
        def _response(cls, value: str) -> str:
            parse_response(value)
            return value

    name = "angles"
    detect, read = staticmethod(detect), staticmethod(read)
