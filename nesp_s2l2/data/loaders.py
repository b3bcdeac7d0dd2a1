"""Readers for polarimetric multi-view datasets on disk → :class:`PolarDataset`.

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
``raw_file_path``: ``load_dataset(root, image_key="raw_file_path")``) or the dtype maximum.
A frame's ``mask_path`` (nerfstudio) is a grey PNG (0 = not observed, applied to every
component) or an ``.npy`` bool array ``(H, W, C, 4)``; it is combined with the raw mask.

:func:`load_training_dataset` is what training reads: the training split from one image key
(e.g. the simulated raw mosaics), the other splits from another (their clean Stokes EXRs, in
the sensor's colour channels), each scored only on the Stokes components training observed.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.data.dofp import mono_stokes
from nesp_s2l2.data.spectral import band_name, channel_wavelengths, check_wavelengths_nm
from nesp_s2l2.data.transforms import frame_intrinsics, frame_pose, frame_size
from nesp_s2l2.data.types import PolarDataset, View
from nesp_s2l2.io.exr import read_stokes_exr_with_channels
from nesp_s2l2.io.raw import RAW_SUFFIXES

__all__ = [
    "load_dataset",
    "load_training_dataset",
    "observed_components",
    "in_channels",
    "view_in_channels",
    "SPLITS",
    "STOKES_FRAME",
    "MONO",
    "IMAGE_KEYS",
]

SPLITS = ("train", "val", "test")
STOKES_FRAME = "mitsuba_camera"
MONO = "mono"  # channel name of one-colour files (s0..s3 without a colour suffix)
# Frame keys naming a view's image: file_path (every layout), raw_file_path (the simulated
# raw mosaic that nesp-datagen writes next to the clean EXR with capture.kind: dofp).
IMAGE_KEYS = ("file_path", "raw_file_path")


def _read_json(path: Path) -> dict[str, Any]:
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


def _estimate_bbox(c2ws: list[torch.Tensor]) -> torch.Tensor:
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


def load_dataset(
    root: str | os.PathLike,
    *,
    channels: list[str] | None = None,
    load_images: bool = True,
    scene_bbox: Any = None,
    dtype: torch.dtype = torch.float32,
    image_key: str = "file_path",
    raw_pattern: str | None = None,
    format: str = "auto",
    **format_options: Any,
) -> PolarDataset:
    """Read a dataset folder (our ``transforms.json`` or per-split ``transforms_<split>.json``,
    or another project's layout: ``format``).

    Args:
        root: dataset folder (or the path of its ``transforms.json``).
        format: ``"nesp"`` (this layout), another project's (:data:`nesp_s2l2.data.formats.FORMATS`:
            that format's reader, docs/formats.md) or ``"auto"`` (detected from the files).
        format_options: further options of that format's reader (e.g. ``mask_background``).
        channels: colour channels to read, in order (default: all, R, G, B order for RGB).
        load_images: read the images (False: cameras only, ``View.stokes`` is None).
        image_key: the frame key naming each view's image: ``file_path`` (default), or e.g.
            ``raw_file_path`` for the simulated raw mosaics of a ``capture.kind: dofp`` set.
        raw_pattern: DoFP sensor of raw mosaic images (default: the file's
            ``capture.sensor``); see the module docstring.
        scene_bbox: ``(2, 3)`` override of the world box that contains the content; default
            the file's ``scene_bbox``, else a box estimated from the cameras.
        dtype: dtype of the Stokes images (poses are float64).

    Returns:
        PolarDataset; ``splits`` holds every split present (views in file order), ``meta``
        the top-level keys of the JSON file(s) other than ``frames`` plus ``layout``.
    """
    from nesp_s2l2.data import formats

    if formats.check_format(format) == formats.AUTO:
        format = formats.detect_format(root)
    if format != "nesp":
        options = {"image_key": image_key, "raw_pattern": raw_pattern}
        defaults = {"image_key": "file_path", "raw_pattern": None}
        given = {k: v for k, v in options.items() if v != defaults[k]}
        return formats.load_dataset(
            root,
            format,
            channels=channels,
            load_images=load_images,
            scene_bbox=scene_bbox,
            dtype=dtype,
            **given,
            **format_options,
        )
    if format_options:
        raise ValueError(f"format 'nesp': unknown options {sorted(format_options)}")
    root = Path(root)
    if root.is_file() and root.suffix == ".json":
        root = root.parent
    if not root.is_dir():
        raise FileNotFoundError(f"dataset folder not found: {root}")
    docs: dict[str, tuple[Path, dict[str, Any]]] = {}
    frames: list[tuple[str, Path, dict[str, Any], dict[str, Any]]] = []
    single = root / "transforms.json"
    if single.is_file():
        layout = "transforms.json"
        doc = _read_json(single)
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
                doc = _read_json(path)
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
    channel_names: list[str] | None = list(channels) if channels is not None else None
    for split, path, doc, fr in frames:
        if image_key not in fr:
            hint = (
                " (frames name their raw mosaic in raw_file_path when the dataset was "
                "generated with capture.kind: dofp)"
                if image_key == "raw_file_path"
                else ""
            )
            raise ValueError(f"{path}: a frame lacks {image_key!r}{hint}")
        rel = str(fr[image_key])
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
                channel_names = names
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
        splits.setdefault(split, []).append(
            View(
                name=name,
                c2w=c2w,
                width=size[0],
                height=size[1],
                fov_x=fov_x,
                stokes=stokes,
                intrinsics=intrinsics,
                mask=mask,
            )
        )
    if channel_names is None:
        channel_names = list(meta.get("channels", ["R", "G", "B"]))
    source = next(iter(docs.values()))[0]
    if load_images and channels is None:
        _check_band_list(meta, channel_names, source)
    all_views = [v for views in splits.values() for v in views]
    if scene_bbox is not None:
        box = _bbox(scene_bbox, Path("scene_bbox argument"))
    elif "scene_bbox" in meta:
        box = _bbox(meta["scene_bbox"], next(iter(docs.values()))[0])
    else:
        box = _estimate_bbox([v.c2w for v in all_views])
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


def in_channels(
    stokes: torch.Tensor, names: list[str], wanted: list[str], source: str
) -> torch.Tensor:
    """A Stokes image ``(H, W, C, 4)`` with colour channels ``names`` in the channels
    ``wanted``: the same, a subset (picked), or ``["mono"]`` from R, G, B (what the mono
    sensor sees, :func:`nesp_s2l2.data.dofp.mono_stokes`). ValueError naming ``source``
    otherwise."""
    if names == wanted:
        return stokes
    if wanted == [MONO] and sorted(names) == ["B", "G", "R"]:
        return mono_stokes(stokes[:, :, [names.index(c) for c in ("R", "G", "B")]])
    missing = [c for c in wanted if c not in names]
    if missing:
        raise ValueError(
            f"{source}: has colour channels {names}, cannot give the training channels {wanted}"
        )
    return stokes[:, :, [names.index(c) for c in wanted]]


def observed_components(views: list[View]) -> torch.Tensor:
    """``(4,)`` bool: which Stokes components some view observes somewhere (a view without
    a mask observes everything; a DoFP capture never observes s3)."""
    seen = torch.zeros(4, dtype=torch.bool)
    for view in views:
        if view.mask is None:
            return torch.ones(4, dtype=torch.bool)
        seen |= view.mask.reshape(-1, 4).any(0)
    return seen


def load_training_dataset(
    root: str | os.PathLike,
    *,
    train_split: str = "train",
    image_key: str = "file_path",
    eval_image_key: str | None = None,
    raw_pattern: str | None = None,
    channels: list[str] | None = None,
    format: str = "auto",
    format_options: dict[str, Any] | None = None,
) -> PolarDataset:
    """The dataset a model is fitted to and scored on (``root`` read in ``format``, with that
    format's reader options ``format_options``: :func:`load_dataset`).

    ``train_split`` is read from each frame's ``image_key`` (:data:`IMAGE_KEYS`), the other
    splits from ``eval_image_key`` (default: the same), converted to the training split's
    colour channels (:func:`in_channels`; a mono sensor's clean reference is the mean of
    R, G, B). Stokes components that no training view observes (s3 of a DoFP camera) are
    masked out of every other split too: a model is not scored on what it never saw (the
    metrics report them as not observed). ``channels`` converts every split to those
    channels first (e.g. ``["mono"]``: clean R, G, B Stokes as a mono sensor would see them).
    """
    for key in (image_key, eval_image_key):
        if key is not None and key not in IMAGE_KEYS:
            raise ValueError(f"image_key: expected one of {IMAGE_KEYS}, got {key!r}")
    options = dict(format_options or {})
    dataset = load_dataset(
        root, image_key=image_key, raw_pattern=raw_pattern, format=format, **options
    )
    if channels is not None and list(channels) != dataset.channels:
        for split, views in dataset.splits.items():
            dataset.splits[split] = [
                view_in_channels(v, dataset.channels, list(channels), f"{dataset.root}: {v.name}")
                for v in views
            ]
        dataset = dataclasses.replace(
            dataset,
            channels=list(channels),
            wavelengths_nm=channel_wavelengths(list(channels), f"{root}: channels"),
        )
    train = dataset.splits.get(train_split) or []
    if eval_image_key not in (None, image_key):
        other = load_dataset(
            root, image_key=eval_image_key, raw_pattern=raw_pattern, format=format, **options
        )
        for split, views in other.splits.items():
            if split == train_split:
                continue
            dataset.splits[split] = [
                view_in_channels(v, other.channels, dataset.channels, f"{dataset.root}: {v.name}")
                for v in views
            ]
    seen = observed_components(train)
    if train and not bool(seen.all()):
        for split, views in dataset.splits.items():
            if split != train_split:
                dataset.splits[split] = [_mask_components(v, seen) for v in views]
    return dataset


def view_in_channels(view: View, names: list[str], wanted: list[str] | None, source: str) -> View:
    """``view`` (colour channels ``names``) with its Stokes image and mask in the channels
    ``wanted``: a subset of ``names`` in any order, or ``["mono"]`` (:func:`in_channels`; a
    component of the mono mix is observed where every colour's is). ``view`` itself when
    ``wanted`` is None or ``names``, or when it has no image; a one-line ValueError naming
    ``source`` for a channel ``names`` lacks."""
    if wanted is None or list(wanted) == list(names) or view.stokes is None:
        return view
    names, wanted = list(names), list(wanted)
    stokes = in_channels(view.stokes, names, wanted, source)
    mask = None
    if view.mask is not None:  # a component is observed in a mono mix when all colours are
        if wanted == [MONO] and names != wanted:
            mask = view.mask.all(dim=2, keepdim=True)
        else:
            mask = view.mask[:, :, [names.index(c) for c in wanted]]
    return dataclasses.replace(view, stokes=stokes, mask=mask)


def _mask_components(view: View, observed: torch.Tensor) -> View:
    """``view`` with the components ``observed`` ``(4,)`` lacks marked unobserved."""
    if view.stokes is None:
        return view
    base = view.mask if view.mask is not None else torch.ones(view.stokes.shape, dtype=torch.bool)
    return dataclasses.replace(view, mask=base & observed)
