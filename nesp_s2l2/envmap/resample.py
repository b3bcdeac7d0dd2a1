"""Spherical resampling of polarized environment maps (paper Sec. 5.2, Eq. 24).

Backward mapping: every destination pixel's viewing direction is located in the source
format and interpolated bilinearly from the four surrounding source pixels (neighbours taken
on the sphere, :mod:`nesp_s2l2.envmap.sampling`). What is interpolated depends on ``method``:

- ``"frame"`` — the conventional way. Each source pixel's Stokes vector is rotated into the
  frame that a chosen frame field (``frame_field``) has at the pixel's own direction, the
  parameters are interpolated, read as that field's frame at the target direction, and
  rotated into the destination frame. ``frame_field``: ``"dst"`` (the destination format's
  field, default), ``"src"`` (the source's), ``"theta_phi"``, ``"duff"``.
- ``"s2l2"`` — S2L2Inv(Σ λ_i S2L2(s_i; F_i); F_target) (Eq. 24).
- ``"s2l2_renorm"`` — the same with the propagation directions interpolated as three more
  channels; the spin-2 part r1..r10 is divided by the norm of the interpolated direction.
- ``"psh"`` — project onto polarized spherical harmonics up to ``order`` L by solid-angle
  quadrature over the source pixels and evaluate at the targets (Yi et al. 2024).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from nesp_s2l2.envmap import grids, psh
from nesp_s2l2.envmap.grids import FORMATS, PerspectiveCamera, grid, pixel_solid_angles
from nesp_s2l2.envmap.sampling import bilinear_neighbours
from nesp_s2l2.frames import camera_frame, rotate_stokes
from nesp_s2l2.s2l2 import from_s2l2, to_s2l2

__all__ = ["METHODS", "FRAME_FIELDS", "resample", "source_resolution", "destination_grid"]

METHODS = ("frame", "s2l2", "s2l2_renorm", "psh")
FRAME_FIELDS = ("dst", "src", "theta_phi", "duff")

Format = str | PerspectiveCamera


def source_resolution(fmt: str, shape: tuple[int, ...]) -> int:
    """The resolution ``res`` of an image of format ``fmt`` from its grid ``shape``."""
    if fmt == "equirect":
        if len(shape) != 2 or shape[1] != 2 * shape[0]:
            raise ValueError(
                f"image: an equirect map has grid shape (res, 2·res), got {tuple(shape)}"
            )
        return int(shape[0])
    if fmt == "cubemap":
        if len(shape) != 3 or shape[0] != 6 or shape[1] != shape[2]:
            raise ValueError(f"image: a cubemap has grid shape (6, res, res), got {tuple(shape)}")
        return int(shape[1])
    raise ValueError(f"src_fmt: unknown source format {fmt!r}; expected one of {FORMATS}")


def destination_grid(dst_fmt: Format, dst_res: int | None) -> tuple[torch.Tensor, torch.Tensor]:
    """``(dirs, frames)`` of a destination: a format name with ``dst_res``, or a camera."""
    if isinstance(dst_fmt, PerspectiveCamera):
        return dst_fmt.grid()
    if dst_fmt not in FORMATS:
        raise ValueError(
            f"dst_fmt: unknown format {dst_fmt!r}; expected one of {FORMATS} or a PerspectiveCamera"
        )
    if dst_res is None:
        raise ValueError(f"dst_res: required for dst_fmt={dst_fmt!r}")
    return grid(dst_fmt, dst_res)


def _field_frames(field: Format, z: torch.Tensor) -> torch.Tensor:
    """Frames of a frame field (format name, field name or camera) at propagation dirs z."""
    if isinstance(field, PerspectiveCamera):
        _, _, up = field.basis()
        up = up.to(z).expand_as(z)
        # The camera field is undefined along ±up (never inside the view): use θφ there.
        along_up = torch.linalg.vector_norm(torch.linalg.cross(z, up, dim=-1), dim=-1) < 1e-9
        safe = torch.where(along_up[:, None], torch.ones_like(z) / 3**0.5, -z)
        frames = camera_frame(safe, up, validate=False)
        return torch.where(along_up[:, None, None], grids.frame_field("theta_phi", z), frames)
    return grids.frame_field(field, z)


def _as_tensor(image: Any) -> tuple[torch.Tensor, bool]:
    if isinstance(image, torch.Tensor):
        return image, False
    return torch.from_numpy(np.ascontiguousarray(np.asarray(image))), True


def resample(
    image: Any,
    src_fmt: str,
    dst_fmt: Format,
    dst_res: int | None = None,
    method: str = "s2l2",
    *,
    frame_field: str = "dst",
    order: int | None = None,
    chunk: int = 65536,
    progress: bool = False,
) -> Any:
    """Resample a polarized spherical image into another format (module docstring).

    Args:
        image: ``(*grid, C, 4)`` (or ``(*grid, 4)``) Stokes parameters in the source format's
            frames; numpy in → numpy out, torch in → torch out (same dtype).
        src_fmt: ``"equirect"`` or ``"cubemap"``; the resolution is read off the shape.
        dst_fmt: ``"equirect"``, ``"cubemap"`` or a :class:`PerspectiveCamera`.
        dst_res: destination resolution (equirect height / cube face size); ignored for a
            camera.
        method: ``"frame"``, ``"s2l2"``, ``"s2l2_renorm"`` or ``"psh"``.
        frame_field: for ``method="frame"``: ``"dst"``, ``"src"``, ``"theta_phi"``, ``"duff"``.
        order: PSH order L, required for ``method="psh"``.
        chunk: destination pixels per block (bounds memory).
        progress: show a tqdm progress bar.

    Returns:
        ``(*dst_grid, C, 4)`` (or ``(*dst_grid, 4)``) Stokes parameters in the destination
        frames.
    """
    if method not in METHODS:
        raise ValueError(f"method: unknown resampling method {method!r}; expected one of {METHODS}")
    if frame_field not in FRAME_FIELDS:
        raise ValueError(f"frame_field: unknown {frame_field!r}; expected one of {FRAME_FIELDS}")
    if frame_field != "dst" and method != "frame":
        raise ValueError(f"frame_field={frame_field!r} applies to method='frame' only")
    if method == "psh":
        if order is None or isinstance(order, bool) or not isinstance(order, int) or order < 0:
            raise ValueError(f"order: method='psh' needs an integer order L >= 0, got {order!r}")
    elif order is not None:
        raise ValueError(f"order={order!r} applies to method='psh' only")
    if chunk < 1:
        raise ValueError(f"chunk: must be >= 1, got {chunk}")

    tensor, was_numpy = _as_tensor(image)
    if not tensor.is_floating_point():
        tensor = tensor.to(torch.float64)
    out_dtype = tensor.dtype
    if tensor.dim() < 1 or tensor.shape[-1] != 4:
        raise ValueError(
            f"image: expected (*grid, C, 4) Stokes parameters, got {tuple(tensor.shape)}"
        )
    nd = 2 if src_fmt == "equirect" else 3
    no_channel = tensor.dim() == nd + 1
    if no_channel:
        tensor = tensor.unsqueeze(-2)
    if tensor.dim() != nd + 2:
        raise ValueError(
            f"image: expected (*grid, C, 4) for src_fmt={src_fmt!r}, got {tuple(tensor.shape)}"
        )
    src_res = source_resolution(src_fmt, tuple(tensor.shape[:nd]))
    if not bool(torch.isfinite(tensor).all()):
        raise ValueError("image: contains non-finite values (NaN or inf)")
    device = tensor.device
    stokes = tensor.to(torch.float64).reshape(-1, tensor.shape[-2], 4)

    src_dirs, src_frames = grid(src_fmt, src_res)
    src_dirs = src_dirs.reshape(-1, 3).to(device)
    src_frames = src_frames.reshape(-1, 3, 3).to(device)
    dst_dirs, dst_frames = destination_grid(dst_fmt, dst_res)
    dst_shape = dst_dirs.shape[:-1]
    dst_dirs = dst_dirs.reshape(-1, 3).to(device)
    dst_frames = dst_frames.reshape(-1, 3, 3).to(device)

    if method == "psh":
        weights = pixel_solid_angles(src_fmt, src_res).reshape(-1).to(device)
        coef = psh.project(stokes, src_frames, weights, order)
        out = psh.evaluate(coef, dst_frames)
    else:
        out = _interpolate(
            stokes,
            src_fmt,
            src_res,
            src_frames,
            dst_fmt,
            dst_dirs,
            dst_frames,
            method,
            frame_field,
            chunk,
            progress,
        )
    out = out.reshape(*dst_shape, stokes.shape[1], 4).to(out_dtype)
    if no_channel:
        out = out.squeeze(-2)
    return out.numpy() if was_numpy else out


def _interpolate(
    stokes: torch.Tensor,
    src_fmt: str,
    src_res: int,
    src_frames: torch.Tensor,
    dst_fmt: Format,
    dst_dirs: torch.Tensor,
    dst_frames: torch.Tensor,
    method: str,
    field_name: str,
    chunk: int,
    progress: bool,
) -> torch.Tensor:
    """Bilinear backward mapping of a precomputed per-source-pixel payload."""
    src_z = src_frames[:, :, 2]
    field: Format | None = None
    if method == "frame":
        field = {"dst": dst_fmt, "src": src_fmt}.get(field_name, field_name)
        payload = rotate_stokes(
            stokes, src_frames[:, None], _field_frames(field, src_z)[:, None], validate=False
        )
    else:
        payload = to_s2l2(stokes, src_frames[:, None], validate=False)  # (Ns, C, 12)
    out = []
    n = dst_dirs.shape[0]
    bar = tqdm(total=n, desc=f"resample {method}", unit="px", disable=not progress, leave=False)
    for start in range(0, n, chunk):
        d = dst_dirs[start : start + chunk]
        f_dst = dst_frames[start : start + chunk]
        idx, w = bilinear_neighbours(src_fmt, src_res, d)
        w = w.to(payload)
        summed = (w[:, :, None, None] * payload[idx]).sum(1)  # (n, C, K)
        if method == "frame":
            assert field is not None
            f_field = _field_frames(field, -d)
            out.append(rotate_stokes(summed, f_field[:, None], f_dst[:, None], validate=False))
        else:
            if method == "s2l2_renorm":
                lam = torch.linalg.vector_norm((w[:, :, None] * src_z[idx]).sum(1), dim=-1)
                lam = torch.where(lam > 0, lam, torch.ones_like(lam))[:, None, None]
                summed = torch.cat(
                    (summed[..., :1], summed[..., 1:11] / lam, summed[..., 11:]), dim=-1
                )
            out.append(from_s2l2(summed, f_dst[:, None], validate=False))
        bar.update(d.shape[0])
    bar.close()
    return torch.cat(out, 0) if out else torch.zeros(0, stokes.shape[1], 4, dtype=stokes.dtype)


def polarizer_intensity(stokes: Any, angle: float = 0.0) -> Any:
    """Intensity behind an ideal linear polarizer at ``angle`` (radians) from the frame's x.

    I = ½ (s0 + cos 2α s1 + sin 2α s2). With α = 0 in the equirect's θφ frames this is the
    longitudinally aligned polarizer of the paper's Fig. 9(a). ``(..., 4)`` → ``(...)``.
    """
    c, s = math.cos(2 * angle), math.sin(2 * angle)
    return 0.5 * (stokes[..., 0] + c * stokes[..., 1] + s * stokes[..., 2])
