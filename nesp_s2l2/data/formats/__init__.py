"""Other projects' multi-view polarimetric datasets, read as they are and written back, and
:func:`load_dataset`, the one way in for every dataset folder.

One module per format and direction, each following that project's own code:

- ``<name>.py`` reads: its :class:`~nesp_s2l2.data.formats.common.Reader` class (``name``,
  typed ``Options``, ``detect(root)``, ``read(root, *, channels, load_images, scene_bbox,
  dtype, **options)``), registered in :data:`READERS`;
- ``<name>_export.py`` writes: ``export(dataset: PolarDataset, out: Path) -> None`` (``out`` is
  an empty folder that the caller, :mod:`nesp_s2l2.cli.export`, creates and swaps in
  atomically), found by :func:`export_dataset`.

Whatever the format, the dataset a reader returns follows docs/interfaces.md and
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
(e.g. ``normalize``, ``mask_background``) are validated by the format's ``Options`` schema
(:func:`reader_options`): an unknown key or a bad value is a one-line ValueError naming it and
the format.

Dispatch: :func:`load_dataset` (``nesp_s2l2.data.load_dataset``, the config key ``data.format``)
takes a name of :data:`FORMATS` or ``"auto"`` (:func:`detect_format`: the first format of
:data:`DETECT_ORDER` whose ``detect`` accepts the folder; ``"nesp"`` is ours).
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import Any

import torch
from pydantic import ValidationError

from nesp_s2l2.data.formats import angles, neisf, nersp, nesp, nespof, pandora, pisr
from nesp_s2l2.data.formats.common import Reader, ReaderOptions
from nesp_s2l2.data.types import PolarDataset

__all__ = [
    "READERS",
    "FORMATS",
    "DETECT_ORDER",
    "AUTO",
    "check_format",
    "detect_format",
    "reader_options",
    "load_dataset",
    "export_dataset",
]

# Most specific first: nespof's real layout and neisf both hold poses_bounds.npy; angles (images
# per polarizer angle next to any cameras, a transforms.json among them) before nesp; nesp last
# (it accepts any transforms*.json, which NeSpoF's synthetic layout also is).
READERS: dict[str, type[Reader]] = {
    r.name: r
    for r in (
        pandora.PandoraReader,
        nersp.NerspReader,
        pisr.PisrReader,
        neisf.NeisfReader,
        nespof.NespofReader,
        angles.AnglesReader,
        nesp.NespReader,
    )
}
DETECT_ORDER = tuple(READERS)
FORMATS = frozenset(READERS)
AUTO = "auto"


def check_format(format: str) -> str:
    """``format`` if it is ``"auto"`` or a name of :data:`FORMATS`; else a one-line
    ValueError listing the names."""
    if format != AUTO and format not in FORMATS:
        names = ", ".join(repr(n) for n in (AUTO, *sorted(FORMATS)))
        raise ValueError(f"format: unknown dataset format {format!r} (known: {names})")
    return format


def reader_options(name: str, options: dict[str, Any]) -> ReaderOptions:
    """``options`` validated by format ``name``'s ``Options`` schema; a one-line ValueError
    naming the format and the unknown keys (and those it takes) or the bad value."""
    schema = READERS[check_format(name)].Options
    unknown = sorted(k for k in options if k not in schema.model_fields)
    if unknown:
        known = ", ".join(schema.model_fields) or "none"
        raise ValueError(f"format {name!r}: unknown options {unknown} (known: {known})")
    try:
        return schema(**options)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(k) for k in err["loc"])
        raise ValueError(
            f"format {name!r}: option {key} = {err['input']!r}: {err['msg']}"
        ) from None


def _folder(root: str | os.PathLike) -> Path:
    root = Path(root)
    if root.is_file() and root.suffix == ".json":
        root = root.parent
    if not root.is_dir():
        raise FileNotFoundError(f"dataset folder not found: {root}")
    return root


def detect_format(root: str | os.PathLike) -> str:
    """The format of the dataset folder ``root`` (the first of :data:`DETECT_ORDER` whose
    reader's ``detect`` accepts it); FileNotFoundError (one line) when none does."""
    root = _folder(root)
    for name, reader in READERS.items():
        if reader.detect(root):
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
    **options: Any,
) -> PolarDataset:
    """Read the dataset folder ``root`` (or the path of its ``transforms.json``) once, in
    ``format`` (``"auto"``: :func:`detect_format`), with that format's reader ``options``
    (:func:`reader_options`, e.g. ``image_key="raw_file_path"``, ``normalize=False``): the
    colour ``channels`` (default: all), images or cameras only (``load_images``), a ``(2, 3)``
    ``scene_bbox`` override, the ``dtype`` of the images (poses are float64)."""
    name = check_format(format)
    root = _folder(root)
    if name == AUTO:
        name = detect_format(root)
    valid = reader_options(name, options)
    return READERS[name].read(
        root,
        channels=channels,
        load_images=load_images,
        scene_bbox=scene_bbox,
        dtype=dtype,
        **valid.model_dump(exclude_defaults=True),
    )


def export_dataset(dataset: PolarDataset, format: str, out: str | os.PathLike) -> None:
    """Write ``dataset`` into the (empty, existing) folder ``out`` in ``format``'s layout."""
    name = check_format(format)
    if name == AUTO:
        raise ValueError("format: name the layout to write ('auto' only reads)")
    importlib.import_module(f"nesp_s2l2.data.formats.{name}_export").export(dataset, Path(out))
