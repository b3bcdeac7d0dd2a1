"""Write a :class:`PolarDataset` in our own layout (read back by
:func:`nesp_s2l2.data.formats.nesp.read`): one ``transforms.json`` whose frames carry their
split, OpenGL ``transform_matrix``, ``fl_x, fl_y, cx, cy, w, h`` (and ``camera_model: OPENCV``
with k1, k2, k3, p1, p2 when distorted), ``<split>/<name>.exr`` Stokes images (channels
``S0.<colour>`` … ``S3.<colour>``, the Mitsuba camera frame) and, for views with a mask,
``<split>/<name>_mask.npy`` (bool ``(H, W, C, 4)``). What another project's dataset becomes
with ``nesp-export --format nesp --in <their folder>``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from nesp_s2l2.data.types import STOKES_FRAME, PolarDataset
from nesp_s2l2.io.exr import write_stokes_exr

__all__ = ["export"]


def export(dataset: PolarDataset, out: Path) -> None:
    """Write ``dataset`` (images loaded) into the empty folder ``out``."""
    frames: list[dict[str, Any]] = []
    todo = [(split, view) for split, views in dataset.splits.items() for view in views]
    for split, view in tqdm(todo, desc="nesp", unit="view"):
        if view.stokes is None:
            raise ValueError(f"{dataset.root}: view {view.name!r} has no Stokes image")
        (out / split).mkdir(exist_ok=True)
        rel = f"{split}/{view.name}.exr"
        write_stokes_exr(out / rel, view.stokes.float().numpy(), dataset.channels)
        intr = view.camera_intrinsics()
        frame: dict[str, Any] = {
            "file_path": rel,
            "split": split,
            "transform_matrix": view.c2w.double().tolist(),
            "w": view.width,
            "h": view.height,
            "fl_x": intr.fl_x,
            "fl_y": intr.fl_y,
            "cx": intr.cx,
            "cy": intr.cy,
        }
        if intr.distorted:
            frame["camera_model"] = "OPENCV"
            frame.update(zip(("k1", "k2", "k3", "p1", "p2"), intr.distortion, strict=True))
        if view.mask is not None:
            frame["mask_path"] = f"{split}/{view.name}_mask.npy"
            np.save(out / frame["mask_path"], view.mask.numpy())
        frames.append(frame)
    doc = {
        "stokes_frame": STOKES_FRAME,
        "channels": list(dataset.channels),
        "scene_bbox": np.asarray(dataset.scene_bbox, dtype=np.float64).tolist(),
        "source": {"root": str(dataset.root), "format": dataset.meta.get("format", "nesp")},
        "frames": frames,
    }
    if "world_from_format" in dataset.meta:
        doc["world_from_format"] = dataset.meta["world_from_format"]
    (out / "transforms.json").write_text(json.dumps(doc, indent=1))
