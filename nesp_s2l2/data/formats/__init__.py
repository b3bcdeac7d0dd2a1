"""Other projects' multi-view polarimetric datasets, read as they are and written back.

One module per format and direction, each following that project's own code:

- ``<name>.py`` reads: ``detect(root: Path) -> bool`` (does this folder hold that layout?) and
  ``read(root: Path, *, channels=None, load_images=True, dtype=torch.float32, scene_bbox=None,
  **format_options) -> PolarDataset``;
- ``<name>_export.py`` writes: ``export(dataset: PolarDataset, out: Path) -> None`` (``out`` is
  an empty folder that the caller, :mod:`nesp_s2l2.cli.export`, creates and swaps in
  atomically).

Whatever the format, the dataset a reader returns follows INTERFACES.md and
docs/conventions.md: ``View.c2w`` is an OpenGL camera-to-world, ``View.intrinsics`` holds the
camera model with pixel centres at (col + 0.5, row + 0.5) even where the peer's loader uses
integer pixels, ``View.stokes`` is ``(H, W, C, 4)`` in the Mitsuba camera frame of each pixel
(x = image right, y = image up, z towards the camera) and ``View.mask`` marks s3 unobserved
where the format holds none. The world may be rescaled / recentred as the peer's loader does
(``meta["world_from_format"]``, a ``(4, 4)`` list, maps the reader's world back to the world the
files were written in, when they differ); directions and orientations are never changed.

Rules for the modules:

- a reader and its exporter do NOT share code for the conventions under test (Stokes scale and
  sign, camera axes, the peer's world-referenced frames): each reads that project's code on its
  own terms and says in its docstring which repository, file and function it follows;
- :mod:`nesp_s2l2.data.formats.common` holds only format-neutral plumbing (OpenCV ``K`` →
  :class:`~nesp_s2l2.data.types.Intrinsics`, IDR's ``world_mat`` decomposition, ``.npz`` keys,
  splits, view counts, masks, one-line errors naming the file and key);
- every error a user can hit is one line naming the file (and the key or value).

Splits. The peers' layouts have no train / test split; a reader takes the split from the
``nesp_export.json`` that our exporters write next to the data
(:func:`nesp_s2l2.data.formats.common.write_export_record`; the peers' own code ignores it),
else holds out every 8th view as ``test`` (LLFF's ``llffhold = 8``) and trains on the rest
(:func:`nesp_s2l2.data.formats.common.assign_splits`). Reader options beyond the common ones
(e.g. ``normalize``, ``mask_background``) are checked against the reader's signature: an
unknown one is a one-line ValueError listing those it takes.

Dispatch: :func:`load_dataset` (and ``nesp_s2l2.data.load_dataset(root, format=...)``, the
experiment config key ``data.format``) takes a name of :data:`FORMATS` or ``"auto"``
(:func:`detect_format`: the first format of :data:`DETECT_ORDER` whose ``detect`` accepts the
folder). ``"nesp"`` is our ``transforms.json`` layout (:mod:`nesp_s2l2.data.loaders`);
``"nespof"`` is NeSpoF's synthetic layout (per-split transforms JSONs, also read by the
``nesp`` reader) and its real one (``poses_bounds.npy``, ``exr/<view>/<λ>.exr``).
"""

from __future__ import annotations

import importlib
import inspect
import os
from pathlib import Path
from typing import Any

import torch

from nesp_s2l2.data.types import PolarDataset

__all__ = [
    "FORMATS",
    "DETECT_ORDER",
    "AUTO",
    "check_format",
    "detect_format",
    "detects",
    "load_dataset",
    "export_dataset",
]

FORMATS = frozenset({"nesp", "nespof", "pandora", "nersp", "neisf", "pisr"})
AUTO = "auto"
# Most specific first: nespof's real layout and neisf both hold poses_bounds.npy; nesp last
# (it accepts any transforms*.json, which NeSpoF's synthetic layout also is).
DETECT_ORDER = ("pandora", "nersp", "pisr", "neisf", "nespof", "nesp")
# Options only our transforms.json reader understands (nesp_s2l2.data.loaders.load_dataset).
TRANSFORMS_OPTIONS = ("image_key", "raw_pattern")


def check_format(format: str) -> str:
    """``format`` if it is ``"auto"`` or a name of :data:`FORMATS`; else a one-line
    ValueError listing the names."""
    if format != AUTO and format not in FORMATS:
        names = ", ".join(repr(n) for n in (AUTO, *sorted(FORMATS)))
        raise ValueError(f"format: unknown dataset format {format!r} (known: {names})")
    return format


def _module(name: str, suffix: str = "") -> Any:
    """The reader (or, with ``suffix="_export"``, writer) module of format ``name``; None when
    this installation has none (each format's modules are developed and merged on their own)."""
    try:
        return importlib.import_module(f"nesp_s2l2.data.formats.{name}{suffix}")
    except ModuleNotFoundError as exc:
        if exc.name != f"nesp_s2l2.data.formats.{name}{suffix}":
            raise
        return None


def _reader(name: str) -> Any:
    module = _module(name)
    if module is None:
        raise ValueError(f"format: no reader for {name!r} in this installation")
    return module


def _check_options(name: str, read: Any, options: dict[str, Any]) -> None:
    """A one-line ValueError naming the options of ``options`` that format ``name``'s reader
    ``read`` does not take, and those it does."""
    params = inspect.signature(read).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    common = {"root", "channels", "load_images", "scene_bbox", "dtype"}
    known = sorted(k for k in params if k not in common)
    unknown = sorted(k for k in options if k not in params or k in common)
    if unknown:
        raise ValueError(
            f"format {name!r}: unknown options {unknown} (known: {', '.join(known) or 'none'})"
        )


def detects(name: str, root: Path) -> bool:
    """Whether format ``name``'s reader recognises the folder ``root``."""
    module = _module(check_format(name))
    return module is not None and bool(module.detect(Path(root)))


def detect_format(root: str | os.PathLike) -> str:
    """The format of the dataset folder ``root`` (the first of :data:`DETECT_ORDER` whose
    reader's ``detect`` accepts it); FileNotFoundError (one line) when none does."""
    root = Path(root)
    if root.is_file() and root.suffix == ".json":
        root = root.parent
    if not root.is_dir():
        raise FileNotFoundError(f"dataset folder not found: {root}")
    for name in DETECT_ORDER:
        if detects(name, root):
            return name
    raise FileNotFoundError(
        f"{root}: no transforms.json or transforms_{{train,val,test}}.json, nor another "
        f"project's layout ({', '.join(n for n in DETECT_ORDER if n != 'nesp')}: docs/formats.md)"
    )


def load_dataset(
    root: str | os.PathLike,
    format: str = AUTO,
    *,
    channels: list[str] | None = None,
    load_images: bool = True,
    scene_bbox: Any = None,
    dtype: torch.dtype = torch.float32,
    **format_options: Any,
) -> PolarDataset:
    """Read the dataset folder ``root`` in ``format`` (``"auto"``: :func:`detect_format`).

    ``format_options`` go to that format's reader (``image_key`` / ``raw_pattern`` only to the
    transforms-JSON readers ``nesp`` and ``nespof``'s synthetic layout); the result follows
    INTERFACES.md whatever the format (module docstring)."""
    name = check_format(format)
    if name == AUTO:
        name = detect_format(root)
    extra = sorted(set(format_options) & set(TRANSFORMS_OPTIONS))
    if extra and name not in ("nesp", "nespof"):
        raise ValueError(
            f"format {name!r}: {', '.join(extra)} applies to transforms JSON layouts only"
        )
    reader = _reader(name)
    _check_options(name, reader.read, format_options)
    return reader.read(
        Path(root),
        channels=channels,
        load_images=load_images,
        scene_bbox=scene_bbox,
        dtype=dtype,
        **format_options,
    )


def export_dataset(dataset: PolarDataset, format: str, out: str | os.PathLike) -> None:
    """Write ``dataset`` into the (empty, existing) folder ``out`` in ``format``'s layout."""
    name = check_format(format)
    if name == AUTO:
        raise ValueError("format: name the layout to write ('auto' only reads)")
    writer = _module(name, "_export")
    if writer is None:
        raise ValueError(f"format: no writer for {name!r} in this installation")
    writer.export(dataset, Path(out))
