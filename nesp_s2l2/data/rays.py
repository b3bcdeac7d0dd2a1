"""Camera rays of a view, exactly as Mitsuba's ``perspective`` sensor traces them.

Pixel (row, col) of a ``W × H`` image is sampled at its centre, film position
``((col + 0.5) / W, (row + 0.5) / H)`` with row 0 at the TOP of the image. Without explicit
intrinsics the horizontal field of view is ``fov_x`` and the principal point the image
centre; with :class:`~nesp_s2l2.data.types.Intrinsics` (nerfstudio / COLMAP ``fl_x, fl_y, cx,
cy`` and OpenCV distortion) the pixel centre (col + 0.5, row + 0.5) is undistorted by
Newton's method on OpenCV's distortion model. Origins are the camera centre (Mitsuba's
``ray.o`` is this point moved to the near-clip plane along ``d``).

Camera axes. The pose is the camera-to-world matrix of transforms.json in the OpenGL
convention of Blender, nerfstudio and instant-ngp: columns right (x), up (y), back (z),
position; the camera looks along −z_cam. COLMAP and OpenCV use x right, y DOWN, z FORWARD
(the camera looks along +z_cam): ``c2w_opengl = c2w_opencv · diag(1, −1, −1, 1)``
(:func:`opencv_to_opengl`). Mitsuba's ``to_world`` of the same camera is
``c2w_opengl · diag(−1, 1, −1, 1)`` (its camera x points left, z forward); the up vector,
camera-to-world applied to (0, 1, 0), is the same in OpenGL and Mitsuba axes.

Stokes frame. Each ray's frame is Mitsuba's camera frame built from those axes: z = −d,
x = normalize(d × up) (image right), y = z × x (image up), up = the OpenGL y axis.
"""

from __future__ import annotations

import math

import torch

from nesp_s2l2.data.types import Intrinsics, PolarDataset, RayBundle, View
from nesp_s2l2.frames import camera_frame

__all__ = [
    "pixel_directions",
    "view_rays",
    "split_rays",
    "distort_normalized",
    "undistort_normalized",
    "opencv_to_opengl",
]

_OPENCV_TO_OPENGL = torch.diag(torch.tensor([1.0, -1.0, -1.0, 1.0], dtype=torch.float64))


def opencv_to_opengl(c2w: torch.Tensor) -> torch.Tensor:
    """A COLMAP/OpenCV camera-to-world matrix (x right, y down, z forward) → the OpenGL one
    (x right, y up, z back) of the same camera: ``c2w · diag(1, −1, −1, 1)``. Its own inverse."""
    c2w = torch.as_tensor(c2w)
    flip = _OPENCV_TO_OPENGL.to(c2w.dtype)[: c2w.shape[-1], : c2w.shape[-1]]
    return c2w @ flip


def distort_normalized(
    x: torch.Tensor, y: torch.Tensor, coeffs: tuple[float, ...]
) -> tuple[torch.Tensor, torch.Tensor]:
    """OpenCV's distortion (k1, k2, k3, p1, p2) of normalized coords (x right, y down)."""
    k1, k2, k3, p1, p2 = coeffs
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return xd, yd


def undistort_normalized(
    xd: torch.Tensor, yd: torch.Tensor, coeffs: tuple[float, ...], iterations: int = 20
) -> tuple[torch.Tensor, torch.Tensor]:
    """Inverse of :func:`distort_normalized` by Newton's method (float64 inside).

    Raises:
        ValueError: the distortion is not invertible there (Newton did not converge to
            1e-9 in ``iterations`` steps, e.g. beyond the fold of a strong barrel).
    """
    k1, k2, k3, p1, p2 = coeffs
    xd64, yd64 = xd.to(torch.float64), yd.to(torch.float64)
    x, y = xd64.clone(), yd64.clone()
    for _ in range(iterations):
        fx, fy = distort_normalized(x, y, coeffs)
        rx, ry = fx - xd64, fy - yd64
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dradial = 2.0 * (k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2))  # d radial / d(r2) · 2
        jxx = radial + x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
        jxy = x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
        jyx = x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
        jyy = radial + y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
        det = jxx * jyy - jxy * jyx
        x = x - (jyy * rx - jxy * ry) / det
        y = y - (-jyx * rx + jxx * ry) / det
    fx, fy = distort_normalized(x, y, coeffs)
    residual = torch.maximum((fx - xd64).abs(), (fy - yd64).abs())
    bad = ~(residual <= 1e-9)
    if bool(bad.any()):
        raise ValueError(
            f"distortion {coeffs} (k1, k2, k3, p1, p2) is not invertible at {int(bad.sum())} "
            f"pixel(s) (max residual {float(residual.nan_to_num(math.inf).max()):.3g})"
        )
    return x.to(xd.dtype), y.to(yd.dtype)


def pixel_directions(
    c2w: torch.Tensor,
    width: int,
    height: int,
    fov_x: float,
    intrinsics: Intrinsics | None = None,
) -> torch.Tensor:
    """Unit camera ray directions d (into the scene) through the pixel centres.

    Args:
        c2w: ``(4, 4)`` (or ``(3, 4)``) OpenGL camera-to-world matrix.
        width, height: image size in pixels.
        fov_x: horizontal field of view in radians, in (0, π) (used when ``intrinsics`` is
            None: square pixels, principal point at the centre).
        intrinsics: focal lengths, principal point, OpenCV distortion (module docstring).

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
    intr = intrinsics or Intrinsics.from_fov(width, height, fov_x)
    if not (intr.fl_x > 0 and intr.fl_y > 0):
        raise ValueError(f"intrinsics: focal lengths must be > 0, got {intr.fl_x}, {intr.fl_y}")
    rot = c2w[:3, :3].to(torch.float64)
    x = (torch.arange(width, dtype=torch.float64) + 0.5 - intr.cx) / intr.fl_x  # right
    y = (torch.arange(height, dtype=torch.float64) + 0.5 - intr.cy) / intr.fl_y  # down
    yy, xx = torch.meshgrid(y, x, indexing="ij")
    if intr.distorted:
        xx, yy = undistort_normalized(xx, yy, intr.distortion)
    d_cam = torch.stack((xx, -yy, -torch.ones_like(xx)), dim=-1)  # OpenGL axes: up, back
    d = d_cam @ rot.T
    d = d / torch.linalg.vector_norm(d, dim=-1, keepdim=True)
    dtype = c2w.dtype if c2w.is_floating_point() else torch.float64
    return d.to(dtype)


def view_rays(view: View, dtype: torch.dtype = torch.float32) -> RayBundle:
    """All rays of one view, row-major (index = row · W + col, row 0 at the top).

    Returns:
        RayBundle with ``origins (H·W, 3)`` (camera centre), ``directions (H·W, 3)``,
        ``camera_frames (H·W, 3, 3)`` = Mitsuba camera frames (z = −d, x = d × up), and
        ``stokes (H·W, C, 4)`` from ``view.stokes`` (None when the view has no image) and
        ``mask (H·W, C, 4)`` from ``view.mask`` (None when it is None).
    """
    c2w = torch.as_tensor(view.c2w).to(torch.float64)
    d = pixel_directions(
        c2w, view.width, view.height, view.fov_x, view.camera_intrinsics()
    ).reshape(-1, 3)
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
    mask = None if view.mask is None else view.mask.reshape(view.height * view.width, -1, 4)
    return RayBundle(
        origins.to(dtype).contiguous(),
        d.to(dtype).contiguous(),
        frames.to(dtype).contiguous(),
        stokes,
        mask,
    )


def split_rays(dataset: PolarDataset, split: str, dtype: torch.dtype = torch.float32) -> RayBundle:
    """All rays of a split, view-major: the rays of view 0 (row-major), then view 1, …

    ``mask`` is None when no view has one; otherwise views without a mask count as fully
    observed."""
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
    mask = None
    if stokes is not None and any(b.mask is not None for b in bundles):
        mask = torch.cat(
            [
                b.mask if b.mask is not None else torch.ones(b.stokes.shape, dtype=torch.bool)
                for b in bundles
            ]
        )
    return RayBundle(
        torch.cat([b.origins for b in bundles]),
        torch.cat([b.directions for b in bundles]),
        torch.cat([b.camera_frames for b in bundles]),
        stokes,
        mask,
    )
