"""Camera rays of a view, exactly as Mitsuba's ``perspective`` sensor traces them.

Pixel (row, col) of a ``W × H`` image is sampled at its centre, film position
``((col + 0.5) / W, (row + 0.5) / H)`` with row 0 at the TOP of the image. The horizontal
field of view is ``fov_x``; the principal point is the image centre. Origins are the camera
centre (Mitsuba's ``ray.o`` is this point moved to the near-clip plane along ``d``).

The camera pose is the OpenGL/Blender camera-to-world matrix of transforms.json (columns:
right, up, back, position; the camera looks along −z_cam). Mitsuba's ``to_world`` of the
same camera is ``c2w · diag(−1, 1, −1, 1)`` (its camera x points left, z forward); the up
vector, camera-to-world applied to (0, 1, 0), is the same in both.
"""

from __future__ import annotations

import math

import torch

from nesp_s2l2.data.types import PolarDataset, RayBundle, View
from nesp_s2l2.frames import camera_frame

__all__ = ["pixel_directions", "view_rays", "split_rays"]


def pixel_directions(c2w: torch.Tensor, width: int, height: int, fov_x: float) -> torch.Tensor:
    """Unit camera ray directions d (into the scene) through the pixel centres.

    Args:
        c2w: ``(4, 4)`` (or ``(3, 4)``) OpenGL camera-to-world matrix.
        width, height: image size in pixels.
        fov_x: horizontal field of view in radians, in (0, π).

    Returns:
        ``(height, width, 3)`` directions in world space, row 0 at the top, in c2w's dtype
        (float64 is used internally).
    """
    if width < 1 or height < 1:
        raise ValueError(f"width, height: must be positive, got {width} x {height}")
    if not 0.0 < fov_x < math.pi:
        raise ValueError(f"fov_x: must be in (0, pi) radians, got {fov_x}")
    c2w = torch.as_tensor(c2w)
    if tuple(c2w.shape[-2:]) not in ((4, 4), (3, 4)) or c2w.dim() != 2:
        raise ValueError(f"c2w: expected a (4, 4) matrix, got shape {tuple(c2w.shape)}")
    rot = c2w[:3, :3].to(torch.float64)
    tan_x = math.tan(0.5 * fov_x)
    tan_y = tan_x * height / width
    cols = (torch.arange(width, dtype=torch.float64) + 0.5) / width
    rows = (torch.arange(height, dtype=torch.float64) + 0.5) / height
    x = (2.0 * cols - 1.0) * tan_x  # right
    y = (1.0 - 2.0 * rows) * tan_y  # up; row 0 at the top
    yy, xx = torch.meshgrid(y, x, indexing="ij")
    d_cam = torch.stack((xx, yy, -torch.ones_like(xx)), dim=-1)
    d = d_cam @ rot.T
    d = d / torch.linalg.vector_norm(d, dim=-1, keepdim=True)
    dtype = c2w.dtype if c2w.is_floating_point() else torch.float64
    return d.to(dtype)


def view_rays(view: View, dtype: torch.dtype = torch.float32) -> RayBundle:
    """All rays of one view, row-major (index = row · W + col, row 0 at the top).

    Returns:
        RayBundle with ``origins (H·W, 3)`` (camera centre), ``directions (H·W, 3)``,
        ``camera_frames (H·W, 3, 3)`` = Mitsuba camera frames (z = −d, x = d × up), and
        ``stokes (H·W, C, 4)`` from ``view.stokes`` (None when the view has no image).
    """
    c2w = torch.as_tensor(view.c2w).to(torch.float64)
    d = pixel_directions(c2w, view.width, view.height, view.fov_x).reshape(-1, 3)
    up = c2w[:3, 1].expand_as(d)
    frames = camera_frame(d, up, validate=False)
    origins = c2w[:3, 3].expand_as(d)
    stokes = None
    if view.stokes is not None:
        image = torch.as_tensor(view.stokes)
        if tuple(image.shape[:2]) != (view.height, view.width) or image.shape[-1] != 4:
            raise ValueError(
                f"view {view.name!r}: stokes has shape {tuple(image.shape)}, expected "
                f"({view.height}, {view.width}, C, 4)"
            )
        stokes = image.reshape(view.height * view.width, -1, 4).to(dtype)
    return RayBundle(
        origins.to(dtype).contiguous(),
        d.to(dtype).contiguous(),
        frames.to(dtype).contiguous(),
        stokes,
    )


def split_rays(dataset: PolarDataset, split: str, dtype: torch.dtype = torch.float32) -> RayBundle:
    """All rays of a split, view-major: the rays of view 0 (row-major), then view 1, …"""
    if split not in dataset.splits:
        raise ValueError(
            f"split: {split!r} not in the dataset at {dataset.root} (has {sorted(dataset.splits)})"
        )
    views = dataset.splits[split]
    if not views:
        raise ValueError(f"split: {split!r} of the dataset at {dataset.root} has no views")
    bundles = [view_rays(v, dtype) for v in views]
    with_images = {b.stokes is not None for b in bundles}
    stokes = torch.cat([b.stokes for b in bundles]) if with_images == {True} else None
    return RayBundle(
        torch.cat([b.origins for b in bundles]),
        torch.cat([b.directions for b in bundles]),
        torch.cat([b.camera_frames for b in bundles]),
        stokes,
    )
