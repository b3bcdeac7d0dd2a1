"""Readers for polarimetric multi-view datasets on disk → :class:`PolarDataset`.

Two layouts (both Blender/NeRF style: ``camera_angle_x`` = horizontal field of view in
radians, per-frame ``file_path`` relative to the folder, with or without ``.exr``, and a 4×4
OpenGL ``transform_matrix`` = camera-to-world):

- **ours** (``nesp-datagen``): one ``transforms.json`` whose frames carry ``"split"``
  (``train`` / ``val`` / ``test``), plus ``stokes_frame``, ``channels``, ``scene_bbox`` and
  generator metadata; EXRs with channels ``S0.R … S3.B``.
- **per-split files** (NeSpoF's synthetic layout, and ours if written that way):
  ``transforms_{train,val,test}.json``; EXRs with channels ``s0 … s3`` (one colour, channel
  name ``"mono"``) or ``S0.R … S3.B``. NeSpoF keeps one folder per wavelength
  (``<root>/550/train/r_0.exr``); when ``file_path`` is not found under the root, numeric
  sub-folders are read as colour channels named by the wavelength.

Stokes images must be in the Mitsuba camera frame (``stokes_frame: "mitsuba_camera"``, the
default when a file does not say).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.data.types import PolarDataset, View
from nesp_s2l2.io.exr import read_stokes_exr_with_channels

__all__ = ["load_dataset", "SPLITS", "STOKES_FRAME", "MONO"]

SPLITS = ("train", "val", "test")
STOKES_FRAME = "mitsuba_camera"
MONO = "mono"  # channel name of one-colour files (s0..s3 without a colour suffix)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        with open(path) as f:
            doc = json.load(f)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: malformed JSON ({exc})") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list):
        raise ValueError(f"{path}: expected an object with a 'frames' list")
    if "camera_angle_x" not in doc:
        raise ValueError(f"{path}: missing 'camera_angle_x' (horizontal field of view, radians)")
    return doc


def _image_paths(root: Path, file_path: str) -> list[tuple[Path, str | None]]:
    """(EXR path, wavelength name or None) for a frame's ``file_path``."""
    rel = file_path[2:] if file_path.startswith("./") else file_path
    candidates = [rel] if rel.lower().endswith(".exr") else [rel + ".exr", rel]
    for cand in candidates:
        if (root / cand).is_file():
            return [(root / cand, None)]
    waves = sorted(
        (p for p in root.iterdir() if p.is_dir() and _is_number(p.name)),
        key=lambda p: float(p.name),
    )
    for cand in candidates:
        found = [(w / cand, w.name) for w in waves if (w / cand).is_file()]
        if found:
            return found
    raise FileNotFoundError(
        f"{root}: image for file_path {file_path!r} not found (tried {candidates}"
        + (f" under wavelength folders {[w.name for w in waves]}" if waves else "")
        + ")"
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
) -> PolarDataset:
    """Read a dataset folder (our ``transforms.json`` or per-split ``transforms_<split>.json``).

    Args:
        root: dataset folder (or the path of its ``transforms.json``).
        channels: colour channels to read, in order (default: all, R, G, B order for RGB).
        load_images: read the EXRs (False: cameras only, ``View.stokes`` is None).
        scene_bbox: ``(2, 3)`` override of the world box that contains the content; default
            the file's ``scene_bbox``, else a box estimated from the cameras.
        dtype: dtype of the Stokes images (poses are float64).

    Returns:
        PolarDataset; ``splits`` holds every split present (views in file order), ``meta``
        the top-level keys of the JSON file(s) other than ``frames`` plus ``layout``.
    """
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
        for key in ("file_path", "transform_matrix"):
            if key not in fr:
                raise ValueError(f"{path}: a frame lacks {key!r}")
        c2w = torch.as_tensor(np.asarray(fr["transform_matrix"], dtype=np.float64))
        if tuple(c2w.shape) != (4, 4):
            raise ValueError(f"{path}: transform_matrix of {fr['file_path']!r} is not 4x4")
        fov_x = float(fr.get("camera_angle_x", doc["camera_angle_x"]))
        width = fr.get("w", doc.get("w"))
        height = fr.get("h", doc.get("h"))
        stokes = None
        if load_images:
            image, names = _read_view_image(root, fr["file_path"], channel_names)
            if channel_names is None:
                channel_names = names
            elif names != channel_names:
                raise ValueError(
                    f"{path}: {fr['file_path']!r} has channels {names}, others {channel_names}"
                )
            if width is not None and (int(width), int(height)) != (image.shape[1], image.shape[0]):
                raise ValueError(
                    f"{path}: {fr['file_path']!r} is {image.shape[1]}x{image.shape[0]} pixels, "
                    f"the JSON says {width}x{height}"
                )
            height, width = image.shape[:2]
            stokes = torch.from_numpy(np.ascontiguousarray(image)).to(dtype)
        if width is None or height is None:
            raise ValueError(f"{path}: no 'w'/'h' and images not loaded: size unknown")
        name = Path(fr["file_path"]).name
        name = name[:-4] if name.lower().endswith(".exr") else name
        splits.setdefault(split, []).append(
            View(
                name=name, c2w=c2w, width=int(width), height=int(height), fov_x=fov_x, stokes=stokes
            )
        )
    if channel_names is None:
        channel_names = list(meta.get("channels", ["R", "G", "B"]))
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
        root=str(root), channels=channel_names, splits=splits, scene_bbox=box, meta=meta
    )
