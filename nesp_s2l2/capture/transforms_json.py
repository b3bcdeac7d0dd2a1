"""The last stage of ``nesp-capture`` (:mod:`nesp_s2l2.capture.pipeline`): the dataset's
``transforms.json`` from the SfM result.

:func:`check_registered` refuses SfM that registered fewer than half the frames (naming the
ones left out). :func:`capture_transforms` levels the world
(:func:`nesp_s2l2.capture.world.world_transform`), takes the scene box from the sparse points
(:func:`nesp_s2l2.capture.world.scene_box`) and writes nerfstudio-style intrinsics (``fl_x, fl_y,
cx, cy, w, h``, ``camera_model: OPENCV``, ``k1, k2, p1, p2``; at the top level when every frame
shares one camera, else per frame) and per frame ``file_path``, ``mask_path``,
``transform_matrix`` (OpenGL camera-to-world) and ``split``.
"""

from __future__ import annotations

from dataclasses import asdict, astuple
from pathlib import Path
from typing import Any

import numpy as np

from nesp_s2l2.capture.raw_folder import CaptureError, RawFrame, listing
from nesp_s2l2.capture.sfm import SfmResult, SfmSettings
from nesp_s2l2.capture.world import scene_box, transform_c2w, world_transform
from nesp_s2l2.data.dofp import pattern_channels
from nesp_s2l2.data.types import STOKES_FRAME, Intrinsics

__all__ = ["GENERATOR", "check_registered", "capture_transforms"]

#: ``generator`` of the transforms.json files (and SfM manifests) that ``nesp-capture`` writes.
GENERATOR = "nesp-capture"


def _intrinsics_keys(intr: Intrinsics, width: int, height: int) -> dict[str, Any]:
    pinhole, lens = ("fl_x", "fl_y", "cx", "cy"), ("k1", "k2", "p1", "p2")
    return {
        "camera_model": "OPENCV",
        **{k: getattr(intr, k) for k in pinhole},
        "w": width,
        "h": height,
        **{k: getattr(intr, k) for k in lens},
    }


def check_registered(frames: list[RawFrame], result: SfmResult) -> list[str]:
    """Stems of the frames SfM left out; CaptureError when it registered fewer than half."""
    registered = {Path(n).stem for n in result.cameras}
    left_out = [fr.path.name for fr in frames if fr.stem not in registered]
    if 2 * (len(frames) - len(left_out)) < len(frames):
        raise CaptureError(
            f"SfM registered {len(frames) - len(left_out)} of {len(frames)} frames, fewer than "
            f"half; left out: {listing(left_out)} (the frames need more overlap and texture)"
        )
    return left_out


def capture_transforms(
    frames: list[RawFrame],
    result: SfmResult,
    *,
    sensor: str,
    white: float,
    up: str,
    held: set[str],
    sfm: SfmSettings,
    raw_dir: Path,
    left_out: list[str],
) -> dict[str, Any]:
    """The transforms.json document of a capture: the frames SfM registered, in the world
    levelled by ``up`` (:data:`nesp_s2l2.capture.world.UP_CHOICES`), the stems in ``held`` as
    ``split: test``; ``sensor``, ``white`` (level), ``sfm`` (settings), ``raw_dir`` and
    ``left_out`` are recorded. CaptureError when every registered frame is held out."""
    by_stem = {Path(n).stem: cam for n, cam in result.cameras.items()}
    kept = [fr for fr in frames if fr.stem in by_stem]
    c2ws = np.stack([by_stem[fr.stem].c2w for fr in kept])
    sim = world_transform(c2ws, result.points, up)
    c2ws = transform_c2w(c2ws, sim)
    box = scene_box(sim.apply(result.points))
    if not any(fr.stem not in held for fr in kept):
        raise CaptureError("every registered frame is held out: nothing left to train on")
    cams = [by_stem[fr.stem] for fr in kept]
    shared = len({(c.camera_id, astuple(c.intrinsics)) for c in cams}) == 1
    top = _intrinsics_keys(cams[0].intrinsics, cams[0].width, cams[0].height) if shared else {}
    frame_docs = []
    for fr, cam, c2w in zip(kept, cams, c2ws, strict=True):
        doc = {
            "file_path": f"images/{fr.stem}.exr",
            "mask_path": f"masks/{fr.stem}.npy",
            "raw": fr.path.name,
            "split": "test" if fr.stem in held else "train",
            "transform_matrix": c2w.tolist(),
        }
        if not shared:
            doc.update(_intrinsics_keys(cam.intrinsics, cam.width, cam.height))
        frame_docs.append(doc)
    return {
        "generator": GENERATOR,
        "stokes_frame": STOKES_FRAME,
        "channels": pattern_channels(sensor),
        **top,
        "capture": {"sensor": sensor, "white_level": white, "source": str(raw_dir)},
        "scene_bbox": box.tolist(),
        "world": {"up": up, "from_sfm": sim.matrix().tolist(), "scale": sim.scale},
        "sfm": {
            "frames": len(frames),
            "registered": len(kept),
            "left_out": left_out,
            "points": int(len(result.points)),
            "reprojection_error_px": result.reprojection_error_px,
            "settings": asdict(sfm),
        },
        "frames": frame_docs,
    }
