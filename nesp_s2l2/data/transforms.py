"""Cameras of a transforms.json frame: pose and intrinsics, in Blender, instant-ngp and
nerfstudio spellings.

Every key may be given at the top level of the file or per frame (the frame wins):

- intrinsics: ``fl_x, fl_y, cx, cy`` in pixels (nerfstudio / instant-ngp; ``fl_y`` defaults
  to ``fl_x``, ``cx, cy`` to the image centre), or Blender's ``camera_angle_x`` (horizontal
  field of view, radians; square pixels, centred principal point); ``w, h`` the image size;
- ``camera_model``: ``PINHOLE`` / ``SIMPLE_PINHOLE`` (no distortion) or ``OPENCV`` with
  ``k1, k2, p1, p2`` (and optionally ``k3``), OpenCV's radial-tangential model (default:
  ``OPENCV`` when a distortion coefficient is given, else ``PINHOLE``);
- ``camera_convention``: axes of ``transform_matrix`` (camera-to-world): ``opengl`` (default:
  Blender, nerfstudio, instant-ngp; x right, y up, the camera looks along −z) or ``opencv``
  (COLMAP; x right, y down, looks along +z), converted to OpenGL on reading.

Pixel conventions (pixel centres at col + 0.5, row + 0.5) and the distortion formulas are
in :class:`nesp_s2l2.data.types.Intrinsics`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.data.rays import opencv_to_opengl
from nesp_s2l2.data.types import Intrinsics

__all__ = [
    "CAMERA_MODELS",
    "CAMERA_CONVENTIONS",
    "POSE_TOL",
    "check_camera_pose",
    "frame_pose",
    "frame_intrinsics",
    "frame_size",
]

#: Largest |RᵀR − I| accepted in a camera-to-world rotation (COLMAP and Blender poses are
#: orthonormal to ~1e-7; text exports with 6 digits to ~1e-5).
POSE_TOL = 1e-3

CAMERA_MODELS = ("PINHOLE", "SIMPLE_PINHOLE", "OPENCV")
CAMERA_CONVENTIONS = ("opengl", "opencv")
_DISTORTION_KEYS = ("k1", "k2", "k3", "p1", "p2")


def _get(doc: dict[str, Any], frame: dict[str, Any], key: str) -> Any:
    return frame[key] if key in frame else doc.get(key)


def _number(value: Any, key: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where}: {key} must be a finite number, got {value!r}")
    return float(value)


def _where(path: Path, frame: dict[str, Any]) -> str:
    return f"{path}: frame {frame.get('file_path', '?')!r}"


def check_camera_pose(c2w: torch.Tensor, where: str) -> torch.Tensor:
    """Raise one line naming ``where`` unless ``c2w`` is a finite ``(4, 4)`` camera-to-world
    matrix whose rotation block is orthonormal within :data:`POSE_TOL`; returns ``c2w``."""
    if not bool(torch.isfinite(c2w).all()):
        bad = torch.nonzero(~torch.isfinite(c2w))[0].tolist()
        value = float(c2w[bad[0], bad[1]])
        raise ValueError(
            f"{where}: transform_matrix has a non-finite entry ({value} at row {bad[0]}, "
            f"column {bad[1]})"
        )
    rot = c2w[:3, :3]
    err = float((rot.T @ rot - torch.eye(3, dtype=rot.dtype)).abs().max())
    if err > POSE_TOL:
        raise ValueError(
            f"{where}: transform_matrix's rotation is not orthonormal (max |RᵀR − I| = "
            f"{err:.3g} > {POSE_TOL:g}; a scaled or sheared camera?)"
        )
    return c2w


def frame_pose(path: Path, doc: dict[str, Any], frame: dict[str, Any]) -> torch.Tensor:
    """``(4, 4)`` float64 OpenGL camera-to-world matrix of a frame."""
    where = _where(path, frame)
    if "transform_matrix" not in frame:
        raise ValueError(f"{where}: lacks 'transform_matrix'")
    try:
        c2w = torch.as_tensor(np.asarray(frame["transform_matrix"], dtype=np.float64))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: transform_matrix is not a 4x4 matrix of numbers") from exc
    if tuple(c2w.shape) != (4, 4):
        raise ValueError(f"{where}: transform_matrix is not 4x4 (shape {tuple(c2w.shape)})")
    check_camera_pose(c2w, where)
    convention = _get(doc, frame, "camera_convention") or "opengl"
    if convention not in CAMERA_CONVENTIONS:
        raise ValueError(
            f"{where}: unknown camera_convention {convention!r} (known: {CAMERA_CONVENTIONS})"
        )
    return opencv_to_opengl(c2w) if convention == "opencv" else c2w


def frame_size(path: Path, doc: dict[str, Any], frame: dict[str, Any]) -> tuple[int, int] | None:
    """(width, height) from the frame's or the file's ``w, h``, or None when absent."""
    w, h = _get(doc, frame, "w"), _get(doc, frame, "h")
    if w is None and h is None:
        return None
    where = _where(path, frame)
    if w is None or h is None:
        raise ValueError(f"{where}: give both 'w' and 'h' (got w={w!r}, h={h!r})")
    size = (int(_number(w, "w", where)), int(_number(h, "h", where)))
    if min(size) < 1 or size != (w, h):
        raise ValueError(f"{where}: w, h must be positive integers, got {w!r}, {h!r}")
    return size


def frame_intrinsics(
    path: Path, doc: dict[str, Any], frame: dict[str, Any], width: int, height: int
) -> tuple[Intrinsics, float]:
    """(intrinsics, horizontal field of view in radians) of a ``width × height`` frame."""
    where = _where(path, frame)
    model = _get(doc, frame, "camera_model")
    coeffs = {k: _get(doc, frame, k) for k in _DISTORTION_KEYS}
    given = {k: _number(v, k, where) for k, v in coeffs.items() if v is not None}
    if model is None:
        model = "OPENCV" if any(given.values()) else "PINHOLE"
    if model not in CAMERA_MODELS:
        raise ValueError(
            f"{where}: unknown camera_model {model!r} (supported: {list(CAMERA_MODELS)})"
        )
    if model != "OPENCV" and any(given.values()):
        raise ValueError(
            f"{where}: camera_model {model} has no distortion, but "
            f"{sorted(k for k, v in given.items() if v)} are given (use OPENCV)"
        )
    fl_x = _get(doc, frame, "fl_x")
    if fl_x is not None:
        fx = _number(fl_x, "fl_x", where)
        fl_y = _get(doc, frame, "fl_y")
        fy = fx if fl_y is None else _number(fl_y, "fl_y", where)
        cx, cy = _get(doc, frame, "cx"), _get(doc, frame, "cy")
        intr = Intrinsics(
            fx,
            fy,
            0.5 * width if cx is None else _number(cx, "cx", where),
            0.5 * height if cy is None else _number(cy, "cy", where),
            **{k: given.get(k, 0.0) for k in _DISTORTION_KEYS},
        )
    elif _get(doc, frame, "camera_angle_x") is not None:
        fov = _number(_get(doc, frame, "camera_angle_x"), "camera_angle_x", where)
        if not 0.0 < fov < math.pi:
            raise ValueError(f"{where}: camera_angle_x must be in (0, pi) radians, got {fov}")
        base = Intrinsics.from_fov(width, height, fov)
        intr = Intrinsics(
            base.fl_x, base.fl_y, base.cx, base.cy, **{k: given.get(k, 0.0) for k in given}
        )
    else:
        raise ValueError(
            f"{where}: intrinsics missing: give fl_x (and fl_y, cx, cy) or camera_angle_x, "
            "for this frame or at the top level of the file"
        )
    if not (intr.fl_x > 0 and intr.fl_y > 0):
        raise ValueError(f"{where}: focal lengths must be > 0, got {intr.fl_x}, {intr.fl_y}")
    return intr, intr.fov_x(width)
