"""Our own layout (format ``nesp``), and every transforms-JSON layout → :class:`PolarDataset`.

Two layouts (both Blender/NeRF style: per-frame ``file_path`` relative to the folder, with or
without ``.exr``, and a 4×4 ``transform_matrix`` = camera-to-world; cameras in Blender,
instant-ngp or nerfstudio spelling, :mod:`nesp_s2l2.data.transforms`: ``camera_angle_x`` or
``fl_x, fl_y, cx, cy``, ``camera_model: OPENCV`` distortion, OpenGL or OpenCV axes):

- **ours** (``nesp-datagen``): one ``transforms.json`` whose frames carry ``"split"``
  (``train`` / ``val`` / ``test``), plus ``stokes_frame``, ``channels``, ``scene_bbox`` and
  generator metadata; EXRs with channels ``S0.R … S3.B``.
- **per-split files** (NeSpoF's synthetic layout, and ours if written that way):
  ``transforms_{train,val,test}.json``; EXRs with channels ``s0 … s3`` (one colour, channel
  name ``"mono"``) or ``S0.R … S3.B``. NeSpoF keeps one folder per wavelength
  (``<root>/550/train/r_0.exr``); when ``file_path`` is not found under the root, numeric
  sub-folders are read as colour channels named by the wavelength.

Spectral datasets (one channel per wavelength band, named by its centre in nm, as
``nesp-datagen`` writes them with ``render.spectral`` and NeSpoF stores them) get
``PolarDataset.wavelengths_nm``. Folder names must all be nanometres (a folder ``0.55`` next
to ``450`` is an error naming both), and a file's ``spectral.bands_nm`` must match its
wavelength folders (:mod:`nesp_s2l2.data.spectral`).

Stokes images must be in the Mitsuba camera frame (``stokes_frame: "mitsuba_camera"``, the
default when a file does not say).

Raw polarization-camera mosaics: a frame image ending in ``.png`` / ``.tif`` is a DoFP raw
mosaic (:mod:`nesp_s2l2.data.dofp`), demosaiced into (s0, s1, s2) with a mask (s3 never
observed, saturated pixels masked). The sensor comes from the ``raw_pattern`` argument or the
file's ``capture.sensor``; the scale from ``capture.white_level`` / ``capture.exposure``
(written by ``nesp-datagen`` with ``capture.kind: dofp``, whose frames name their raw mosaic in
``raw_file_path``: option ``image_key="raw_file_path"``) or the dtype maximum.
A frame's ``mask_path`` (nerfstudio) is a grey PNG (0 = not observed, applied to every
component) or an ``.npy`` bool array ``(H, W, C, 4)``; it is combined with the raw mask.

Reader options (:class:`NespReader`): ``image_key`` names each frame's image, and with
``eval_image_key`` the splits other than ``train_split`` are read from another key in the same
pass (e.g. the simulated raw mosaics for training, their clean Stokes EXRs, put in the sensor's
colour channels, for scoring); ``raw_pattern`` is the DoFP sensor of raw mosaics.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from nesp_s2l2.data.dofp import PATTERNS
from nesp_s2l2.data.formats.common import Reader, ReaderOptions
from nesp_s2l2.data.spectral import band_name, channel_wavelengths, check_wavelengths_nm
from nesp_s2l2.data.training_set import view_in_channels
from nesp_s2l2.data.transforms import frame_intrinsics, frame_pose, frame_size
from nesp_s2l2.data.types import IMAGE_KEYS, MONO, SPLITS, STOKES_FRAME, PolarDataset, View
from nesp_s2l2.io.exr import read_stokes_exr_with_channels
from nesp_s2l2.io.raw import RAW_SUFFIXES

__all__ = ["detect", "read", "read_frames_json", "estimate_scene_box"]


def detect(root: Path) -> bool:
    """A ``transforms.json`` or any ``transforms_<split>.json`` in ``root``."""
    return (root / "transforms.json").is_file() or any(root.glob("transforms_*.json"))


def read_frames_json(path: Path) -> dict[str, Any]:
    """A transforms.json-style document: an object with a ``frames`` list (one-line
    ValueError naming ``path`` otherwise)."""
    try:
        with open(path) as f:
            doc = json.load(f)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: malformed JSON ({exc})") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list):
        raise ValueError(f"{path}: expected an object with a 'frames' list")
    return doc


def _image_paths(root: Path, file_path: str) -> list[tuple[Path, str | None]]:
    """(EXR path, wavelength name or None) for a frame's ``file_path``."""
    rel = file_path[2:] if file_path.startswith("./") else file_path
    candidates = [rel] if rel.lower().endswith(".exr") else [rel + ".exr", rel]
    for cand in candidates:
        if (root / cand).is_file():
            return [(root / cand, None)]
    waves = _wavelength_folders(root)
    for cand in candidates:
        found = [(w / cand, w.name) for w in waves if (w / cand).is_file()]
        if found:
            return found
    raise FileNotFoundError(
        f"{root}: image for file_path {file_path!r} not found (tried {candidates}"
        + (f" under wavelength folders {[w.name for w in waves]}" if waves else "")
        + ")"
    )


def _wavelength_folders(root: Path) -> list[Path]:
    """Numeric sub-folders of ``root`` (NeSpoF's one folder per wavelength), by wavelength;
    ValueError when their names are not all nanometres."""
    waves = sorted(
        (p for p in root.iterdir() if p.is_dir() and _is_number(p.name)),
        key=lambda p: float(p.name),
    )
    check_wavelengths_nm([float(p.name) for p in waves], f"{root}: wavelength folders")
    return waves


def _check_band_list(meta: dict[str, Any], channels: list[str], source: Path) -> None:
    """A file's ``spectral.bands_nm`` must name exactly the wavelength channels read."""
    spectral = meta.get("spectral")
    if not isinstance(spectral, dict) or "bands_nm" not in spectral:
        return
    bands = check_wavelengths_nm(list(spectral["bands_nm"]), f"{source}: spectral.bands_nm")
    found = channel_wavelengths(channels, f"{source}: channels") or []
    if [band_name(b) for b in bands] != [band_name(w) for w in found]:
        raise ValueError(
            f"{source}: spectral.bands_nm {[float(band_name(b)) for b in bands]} does not "
            f"match the wavelength folders / channels {channels}"
        )


def _is_number(name: str) -> bool:
    try:
        float(name)
    except ValueError:
        return False
    return True


def _read_view_image(
    root: Path, file_path: str, channels: list[str] | None
) -> tuple[np.ndarray, list[str]]:
    parts = _image_paths(root, file_path)
    if parts[0][1] is None:
        wanted = None if channels is None else ["" if c == MONO else c for c in channels]
        image, colours = read_stokes_exr_with_channels(parts[0][0], wanted)
        return image, [MONO if c == "" else c for c in colours]
    images, names = [], []
    for path, wave in parts:
        image, colours = read_stokes_exr_with_channels(path)
        images.append(image)
        names.extend(wave if c == "" else f"{wave}.{c}" for c in colours)
    stokes = np.concatenate(images, axis=2)
    if channels is not None:
        missing = [c for c in channels if c not in names]
        if missing:
            raise ValueError(f"{root}: channels {missing} not found for {file_path!r} ({names})")
        stokes = stokes[:, :, [names.index(c) for c in channels]]
        names = list(channels)
    return stokes, names


def _read_raw_view(
    root: Path, rel: str, doc: dict[str, Any], path: Path, raw_pattern: str | None
) -> tuple[np.ndarray, list[str], np.ndarray]:
    """(Stokes (H, W, C, 4), channel names, mask) of a raw DoFP mosaic frame image."""
    from nesp_s2l2.data.dofp import pattern_channels, raw_image_to_stokes

    capture = doc.get("capture") or {}
    pattern = raw_pattern or capture.get("sensor")
    if pattern is None:
        raise ValueError(
            f"{path}: {rel!r} is a raw mosaic but the sensor is unknown: pass raw_pattern= "
            "(e.g. 'IMX250MZR') or set capture.sensor in the file"
        )
    stokes, mask = raw_image_to_stokes(
        root / rel,
        pattern,
        white_level=capture.get("white_level"),
        exposure=float(capture.get("exposure", 1.0)),
    )
    return stokes, pattern_channels(pattern), mask


def _read_mask_file(root: Path, rel: str, shape: tuple[int, ...], source: Path) -> np.ndarray:
    """A frame's ``mask_path`` → bool ``shape`` (H, W, C, 4) array; errors name the file."""
    file = root / rel
    if not file.is_file():
        raise FileNotFoundError(f"{source}: mask_path {rel!r} not found under {root}")
    if file.suffix.lower() == ".npy":
        mask = np.load(file)
        if mask.dtype != np.bool_ or mask.shape != shape:
            raise ValueError(
                f"{file}: a .npy mask must be bool shaped like its Stokes image {shape} "
                f"(H, W, C, 4), got {mask.dtype} {mask.shape}"
            )
        return mask
    import imageio.v3 as iio

    grey = np.asarray(iio.imread(file))
    if grey.ndim == 3:
        grey = grey[..., 0]
    if grey.shape != shape[:2]:
        raise ValueError(
            f"{file}: mask is {grey.shape[1]}x{grey.shape[0]} pixels, its image "
            f"{shape[1]}x{shape[0]}"
        )
    return np.broadcast_to((grey > 0)[:, :, None, None], shape).copy()


def estimate_scene_box(c2ws: list[torch.Tensor]) -> torch.Tensor:
    """A box around the point closest to all optical axes (for files without scene_bbox)."""
    centres = torch.stack([c[:3, 3] for c in c2ws])
    axes = torch.stack([-c[:3, 2] for c in c2ws])
    eye = torch.eye(3, dtype=torch.float64)
    proj = eye - axes[:, :, None] * axes[:, None, :]
    a = proj.sum(0)
    b = (proj @ centres[:, :, None]).sum(0)[:, 0]
    try:
        target = torch.linalg.solve(a, b) if len(c2ws) > 1 else centres[0] + axes[0]
    except RuntimeError:  # singular: all axes parallel
        target = centres.mean(0)
    half = 0.5 * torch.linalg.vector_norm(centres - target, dim=-1).median()
    return torch.stack((target - half, target + half))


def _bbox(value: Any, source: Path) -> torch.Tensor:
    box = torch.as_tensor(np.asarray(value, dtype=np.float64))
    if tuple(box.shape) != (2, 3) or not bool((box[1] > box[0]).all()):
        raise ValueError(f"{source}: scene_bbox must be [[xmin, ymin, zmin], [xmax, ymax, zmax]]")
    return box


def read(
    root: Path,
    *,
    channels: list[str] | None = None,
    load_images: bool = True,
    scene_bbox: Any = None,
    dtype: torch.dtype = torch.float32,
    image_key: str = "file_path",
    eval_image_key: str | None = None,
    train_split: str = "train",
    raw_pattern: str | None = None,
) -> PolarDataset:
    """Read the folder ``root`` (module docstring; the options: :class:`NespReader`). Colour
    ``channels`` default to all (R, G, B order for RGB); ``scene_bbox`` to the file's, else a
    box estimated from the cameras. ``splits`` holds every split present (views in file
    order), ``meta`` the top-level keys of the JSON file(s) other than ``frames``, and
    ``layout``."""
    root = Path(root)
    docs: dict[str, tuple[Path, dict[str, Any]]] = {}
    frames: list[tuple[str, Path, dict[str, Any], dict[str, Any]]] = []
    single = root / "transforms.json"
    if single.is_file():
        layout = "transforms.json"
        doc = read_frames_json(single)
        docs["all"] = (single, doc)
        for fr in doc["frames"]:
            split = fr.get("split", "train")
            if split not in SPLITS:
                raise ValueError(f"{single}: frame split {split!r} is not one of {SPLITS}")
            frames.append((split, single, doc, fr))
    else:
        layout = "transforms_<split>.json"
        for split in SPLITS:
            path = root / f"transforms_{split}.json"
            if path.is_file():
                doc = read_frames_json(path)
                docs[split] = (path, doc)
                frames.extend((split, path, doc, fr) for fr in doc["frames"])
        if not docs:
            raise FileNotFoundError(
                f"{root}: no transforms.json or transforms_{{train,val,test}}.json"
            )
    meta: dict[str, Any] = {}
    for path, doc in docs.values():
        frame_kind = doc.get("stokes_frame", STOKES_FRAME)
        if frame_kind != STOKES_FRAME:
            raise ValueError(
                f"{path}: stokes_frame {frame_kind!r} is not supported (only {STOKES_FRAME!r})"
            )
        for key, value in doc.items():
            if key != "frames":
                meta.setdefault(key, value)
    meta["layout"] = layout
    meta.setdefault("stokes_frame", STOKES_FRAME)

    splits: dict[str, list[View]] = {}
    eval_key = eval_image_key or image_key
    # the channels of each image key's views (one read; the eval views end in the training's)
    names_of: dict[str, list[str] | None] = dict.fromkeys(
        (image_key, eval_key), None if channels is None else list(channels)
    )
    for split, path, doc, fr in frames:
        key = image_key if split == train_split else eval_key
        if key not in fr:
            hint = (
                " (frames name their raw mosaic in raw_file_path when the dataset was "
                "generated with capture.kind: dofp)"
                if key == "raw_file_path"
                else ""
            )
            raise ValueError(f"{path}: a frame lacks {key!r}{hint}")
        rel = str(fr[key])
        channel_names = names_of[key]
        c2w = frame_pose(path, doc, fr)
        size = frame_size(path, doc, fr)
        stokes = mask = None
        if load_images:
            if Path(rel).suffix.lower() in RAW_SUFFIXES:
                image, names, mask_np = _read_raw_view(root, rel, doc, path, raw_pattern)
                if channel_names is not None and names != channel_names:
                    missing = [c for c in channel_names if c not in names]
                    if missing:
                        raise ValueError(f"{path}: channels {missing} not in {rel!r} ({names})")
                    pick = [names.index(c) for c in channel_names]
                    image, mask_np, names = image[:, :, pick], mask_np[:, :, pick], channel_names
            else:
                image, names = _read_view_image(root, rel, channel_names)
                mask_np = None
            if channel_names is None:
                channel_names = names_of[key] = names
            elif names != channel_names:
                raise ValueError(f"{path}: {rel!r} has channels {names}, others {channel_names}")
            if size is not None and size != (image.shape[1], image.shape[0]):
                raise ValueError(
                    f"{path}: {rel!r} is {image.shape[1]}x{image.shape[0]} pixels, "
                    f"the JSON says {size[0]}x{size[1]}"
                )
            size = (image.shape[1], image.shape[0])
            if fr.get("mask_path") is not None:
                from_file = _read_mask_file(root, str(fr["mask_path"]), image.shape, path)
                mask_np = from_file if mask_np is None else mask_np & from_file
            stokes = torch.from_numpy(np.ascontiguousarray(image)).to(dtype)
            mask = None if mask_np is None else torch.from_numpy(np.ascontiguousarray(mask_np))
        if size is None:
            raise ValueError(f"{path}: no 'w'/'h' and images not loaded: size unknown")
        intrinsics, fov_x = frame_intrinsics(path, doc, fr, *size)
        name = Path(rel).name
        for suffix in (".exr", *RAW_SUFFIXES):
            name = name[: -len(suffix)] if name.lower().endswith(suffix) else name
        view = View(name, c2w, size[0], size[1], fov_x, stokes, intrinsics, mask)
        splits.setdefault(split, []).append(view)
    channel_names = names_of[image_key] or names_of[eval_key]
    if channel_names is None:
        channel_names = list(meta.get("channels", ["R", "G", "B"]))
    source = next(iter(docs.values()))[0]
    if load_images and channels is None:
        for names in {tuple(n) for n in names_of.values() if n is not None}:
            _check_band_list(meta, list(names), source)
    if names_of[eval_key] not in (None, channel_names):
        for split, views in splits.items():
            if split != train_split:
                splits[split] = [
                    view_in_channels(v, names_of[eval_key], channel_names, f"{root}: {v.name}")
                    for v in views
                ]
    all_views = [v for views in splits.values() for v in views]
    if scene_bbox is not None:
        box = _bbox(scene_bbox, Path("scene_bbox argument"))
    elif "scene_bbox" in meta:
        box = _bbox(meta["scene_bbox"], next(iter(docs.values()))[0])
    else:
        box = estimate_scene_box([v.c2w for v in all_views])
        meta["scene_bbox_estimated"] = True
    if not math.isfinite(float(box.abs().max())):
        raise ValueError(f"{root}: scene_bbox is not finite: {box.tolist()}")
    return PolarDataset(
        root=str(root),
        channels=channel_names,
        splits=splits,
        scene_bbox=box,
        meta=meta,
        wavelengths_nm=channel_wavelengths(channel_names, f"{source}: channels"),
    )


class NespReader(Reader):
    class Options(ReaderOptions):
        image_key: Literal[IMAGE_KEYS] = "file_path"  # the frame key naming each view's image
        # The frame key of the splits other than train_split (None: image_key)
        eval_image_key: Literal[IMAGE_KEYS] | None = None
        train_split: str = "train"  # the split read from image_key when eval_image_key differs
        raw_pattern: Literal[PATTERNS] | None = (
            None  # DoFP sensor of raw mosaics (None: the file's)
        )

    name = "nesp"
    detect, read = staticmethod(detect), staticmethod(read)
