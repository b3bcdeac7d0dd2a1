"""``nesp_export.json``: what ``nesp-export`` knows about a dataset that a peer's layout cannot
hold (our split of each view, the scene box, the world scale the export applied).

The peers' own loaders ignore the file. Our readers use it when it is there, so that a
dataset exported and read back has its splits and box again; without it (a dataset made by
that project) every view is a training view and the box comes from the format's own bounds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.io.atomic import write_json_atomic

__all__ = ["SIDECAR", "write_sidecar", "read_sidecar"]

SIDECAR = "nesp_export.json"


def write_sidecar(
    out: Path, dataset: PolarDataset, fmt: str, names: list[str], extra: dict[str, Any]
) -> None:
    """Write ``out/nesp_export.json``: ``names`` are the exported views in file order (split
    order of ``dataset.splits``), ``extra`` is the format's own record (e.g. its world scale)."""
    splits = [split for split, views in dataset.splits.items() for _ in views]
    write_json_atomic(
        out / SIDECAR,
        {
            "format": fmt,
            "source": str(dataset.root),
            "channels": list(dataset.channels),
            "views": [{"name": n, "split": s} for n, s in zip(names, splits, strict=True)],
            **extra,
        },
    )


def read_sidecar(root: Path, fmt: str, count: int) -> dict[str, Any] | None:
    """``root/nesp_export.json`` if present (None otherwise); ValueError naming the file
    when it was written for another format or names another number of views."""
    path = root / SIDECAR
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: malformed JSON ({exc})") from exc
    if doc.get("format") != fmt:
        raise ValueError(f"{path}: format {doc.get('format')!r}, expected {fmt!r}")
    views = doc.get("views")
    if not isinstance(views, list) or len(views) != count:
        got = len(views) if isinstance(views, list) else views
        raise ValueError(f"{path}: views lists {got} views, the dataset has {count}")
    return doc
