"""Our own layout: ``transforms.json`` (or ``transforms_<split>.json``) with Stokes EXRs in the
Mitsuba camera frame, read by :func:`nesp_s2l2.data.loaders.load_dataset`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from nesp_s2l2.data.types import PolarDataset

__all__ = ["detect", "read"]


def detect(root: Path) -> bool:
    """A ``transforms.json`` or any ``transforms_<split>.json`` in ``root``."""
    return (root / "transforms.json").is_file() or any(root.glob("transforms_*.json"))


def read(root: Path, **options: Any) -> PolarDataset:
    """:func:`nesp_s2l2.data.loaders.load_dataset` (all its keyword options)."""
    from nesp_s2l2.data.loaders import load_dataset

    return load_dataset(root, format="nesp", **options)
