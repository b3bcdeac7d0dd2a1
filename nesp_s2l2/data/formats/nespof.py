"""NeSpoF's datasets (Kim et al., CVPR 2023). The synthetic layout — per-split
``transforms_{train,val,test}.json`` with one folder per wavelength (``<root>/550/train/r_0.exr``)
— is a per-split transforms layout that :func:`nesp_s2l2.data.loaders.load_dataset` reads (its
module docstring); the real layout (``poses_bounds.npy``, ``exr/<view>/<λ>.exr``) plugs in here."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from nesp_s2l2.data.loaders import _is_number
from nesp_s2l2.data.types import PolarDataset

__all__ = ["detect", "read"]


def detect(root: Path) -> bool:
    """NeSpoF's synthetic layout: per-split transforms JSONs (no ``transforms.json``) next to
    numeric wavelength folders."""
    if (root / "transforms.json").is_file() or not any(root.glob("transforms_*.json")):
        return False
    return any(p.is_dir() and _is_number(p.name) for p in root.iterdir())


def read(root: Path, **options: Any) -> PolarDataset:
    """The synthetic layout through :func:`nesp_s2l2.data.loaders.load_dataset`."""
    from nesp_s2l2.data.loaders import load_dataset

    return load_dataset(root, format="nesp", **options)
