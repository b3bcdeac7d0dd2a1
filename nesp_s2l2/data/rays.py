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

One way to make rays. :func:`pixel_rays` computes origins, directions and frames for any
pixels of any cameras (each ray its own pose and intrinsics); :func:`pixel_directions`,
:func:`view_rays` (every pixel of a view) and :class:`SplitRays` (the pixels a training batch
or a render chunk draws, made when drawn: a split's rays are never all held at once) call it,
so the rays of a pixel are the same bits whichever way they were asked for;
:class:`DownscaledRays` (the split at 1/f of its resolution, for coarse-to-fine training)
calls it at the centres of f × f pixel blocks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from nesp_s2l2.data.types import Intrinsics, PolarDataset, RayBundle, View
from nesp_s2l2.frames import camera_frame

__all__ = [
    "pixel_directions",
    "pixel_rays",
    "view_rays",
    "split_rays",
    "split_views",
    "SplitRays",
    "DownscaledRays",
    "CameraTable",
    "grid_offsets",
    "locate_in_grids",
    "distort_normalized",
    "undistort_normalized",
    "opencv_to_opengl",
]

Coefficients = Sequence[float] | Sequence[torch.Tensor]

_OPENCV_TO_OPENGL = torch.diag(torch.tensor([1.0, -1.0, -1.0, 1.0], dtype=torch.float64))


def opencv_to_opengl(c2w: torch.Tensor) -> torch.Tensor:
    """A COLMAP/OpenCV camera-to-world matrix (x right, y down, z forward) → the OpenGL one
    (x right, y up, z back) of the same camera: ``c2w · diag(1, −1, −1, 1)``. Its own inverse."""
    c2w = torch.as_tensor(c2w)
    flip = _OPENCV_TO_OPENGL.to(c2w.dtype)[: c2w.shape[-1], : c2w.shape[-1]]
    return c2w @ flip


def distort_normalized(
    x: torch.Tensor, y: torch.Tensor, coeffs: Coefficients
) -> tuple[torch.Tensor, torch.Tensor]:
    """OpenCV's distortion (k1, k2, k3, p1, p2) of normalized coords (x right, y down).

    ``coeffs``: five numbers, or five tensors broadcasting against ``x`` (one camera's
    coefficients per coordinate)."""
    k1, k2, k3, p1, p2 = coeffs
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return xd, yd


def undistort_normalized(
    xd: torch.Tensor, yd: torch.Tensor, coeffs: Coefficients, iterations: int = 20
) -> tuple[torch.Tensor, torch.Tensor]:
    """Inverse of :func:`distort_normalized` by Newton's method (float64 inside); ``coeffs``
    as there (numbers, or per-coordinate tensors).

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
        first = int(bad.reshape(-1).nonzero()[0])
        named = tuple(
            float(c.expand_as(bad).reshape(-1)[first]) if torch.is_tensor(c) else float(c)
            for c in coeffs
        )
        raise ValueError(
            f"distortion {named} (k1, k2, k3, p1, p2) is not invertible at {int(bad.sum())} "
            f"pixel(s) (max residual {float(residual.nan_to_num(math.inf).max()):.3g})"
        )
    return x.to(xd.dtype), y.to(yd.dtype)


def intrinsics_vector(intrinsics: Intrinsics) -> torch.Tensor:
    """``(9,)`` float64: fl_x, fl_y, cx, cy, k1, k2, k3, p1, p2 (the rows of
    :class:`CameraTable` and the ``intrinsics`` of :func:`pixel_rays`)."""
    i = intrinsics
    return torch.tensor(
        [i.fl_x, i.fl_y, i.cx, i.cy, i.k1, i.k2, i.k3, i.p1, i.p2], dtype=torch.float64
    )


def pixel_rays(
    c2w: torch.Tensor,
    intrinsics: torch.Tensor,
    rows: torch.Tensor,
    cols: torch.Tensor,
    frames: bool = True,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """The camera rays through pixel centres (row, col) — the one place rays are made.

    Every operation is elementwise per ray (no reduction across rays, no matrix product
    whose blocking depends on N), so a pixel's ray is the same bits whether it is made alone,
    in a batch or with its whole view.

    Args:
        c2w: ``(N, 4, 4)`` (or ``(N, 3, 4)``) OpenGL camera-to-world matrices, one per ray,
            or one ``(4, 4)`` (``(3, 4)``) for all; float64.
        intrinsics: ``(N, 9)`` or ``(9,)`` float64 rows of :func:`intrinsics_vector`
            (fl_x, fl_y, cx, cy, k1, k2, k3, p1, p2).
        rows, cols: ``(N,)`` float64 pixel indices (row 0 at the top, column 0 at the left).
        frames: also make the Mitsuba camera frames.

    Returns:
        float64 ``origins (N, 3)`` (camera centres), ``directions (N, 3)`` (unit, into the
        scene), ``camera_frames (N, 3, 3)`` (z = −d, x = normalize(d × up)) or None without
        ``frames``.
    """
    if rows.dim() != 1 or rows.shape != cols.shape:
        raise ValueError(
            f"rows, cols: expected two (N,) tensors, got {tuple(rows.shape)}, {tuple(cols.shape)}"
        )
    n = rows.shape[0]
    if tuple(c2w.shape[-2:]) not in ((4, 4), (3, 4)) or c2w.shape[:-2] not in ((), (n,)):
        raise ValueError(f"c2w: expected (4, 4) or ({n}, 4, 4), got {tuple(c2w.shape)}")
    if intrinsics.shape not in ((9,), (n, 9)):
        raise ValueError(f"intrinsics: expected (9,) or ({n}, 9), got {tuple(intrinsics.shape)}")
    c2w = c2w.expand(n, *c2w.shape[-2:]) if c2w.dim() == 2 else c2w
    intrinsics = intrinsics.expand(n, 9) if intrinsics.dim() == 1 else intrinsics
    fl_x, fl_y, cx, cy = intrinsics[:, :4].unbind(-1)
    xx = (cols + 0.5 - cx) / fl_x  # right
    yy = (rows + 0.5 - cy) / fl_y  # down
    distortion = intrinsics[:, 4:]
    distorted = (distortion != 0).any(-1)
    if bool(distorted.all()):
        xx, yy = undistort_normalized(xx, yy, tuple(distortion.unbind(-1)))
    elif bool(distorted.any()):
        sel = distorted.nonzero().squeeze(1)
        xu, yu = undistort_normalized(xx[sel], yy[sel], tuple(distortion[sel].unbind(-1)))
        xx, yy = xx.index_put((sel,), xu), yy.index_put((sel,), yu)
    d_cam = torch.stack((xx, -yy, -torch.ones_like(xx)), dim=-1)  # OpenGL axes: up, back
    rot = c2w[:, :3, :3]
    d = rot[:, :, 0] * d_cam[:, 0:1] + rot[:, :, 1] * d_cam[:, 1:2] + rot[:, :, 2] * d_cam[:, 2:3]
    d = d / torch.linalg.vector_norm(d, dim=-1, keepdim=True)
    origins = c2w[:, :3, 3]
    if not frames:
        return origins, d, None
    return origins, d, camera_frame(d, c2w[:, :3, 1], validate=False)


def _check_size_fov(width: int, height: int, fov_x: float) -> None:
    if width < 1 or height < 1:
        raise ValueError(f"width, height: must be positive, got {width} x {height}")
    if not 0.0 < fov_x < math.pi:
        raise ValueError(f"fov_x: must be in (0, pi) radians, got {fov_x}")


def _check_focal(intrinsics: Intrinsics) -> None:
    if not (intrinsics.fl_x > 0 and intrinsics.fl_y > 0):
        raise ValueError(
            f"intrinsics: focal lengths must be > 0, got {intrinsics.fl_x}, {intrinsics.fl_y}"
        )


def _check_c2w(c2w: torch.Tensor, source: str = "c2w") -> None:
    if c2w.dim() != 2 or tuple(c2w.shape) not in ((4, 4), (3, 4)):
        raise ValueError(f"{source}: expected a (4, 4) matrix, got shape {tuple(c2w.shape)}")


def _pixel_grid(width: int, height: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``(H·W,)`` float64 rows and columns of every pixel, row-major."""
    rows, cols = torch.meshgrid(
        torch.arange(height, dtype=torch.float64),
        torch.arange(width, dtype=torch.float64),
        indexing="ij",
    )
    return rows.reshape(-1), cols.reshape(-1)


def pixel_directions(
    c2w: torch.Tensor,
    width: int,
    height: int,
    fov_x: float,
    intrinsics: Intrinsics | None = None,
) -> torch.Tensor:
    """Unit camera ray directions d (into the scene) through the pixel centres
    (:func:`pixel_rays` at every pixel).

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
    _check_size_fov(width, height, fov_x)
    c2w = torch.as_tensor(c2w)
    _check_c2w(c2w)
    intr = intrinsics or Intrinsics.from_fov(width, height, fov_x)
    _check_focal(intr)
    rows, cols = _pixel_grid(width, height)
    _, d, _ = pixel_rays(c2w.to(torch.float64), intrinsics_vector(intr), rows, cols, False)
    dtype = c2w.dtype if c2w.is_floating_point() else torch.float64
    return d.reshape(height, width, 3).to(dtype)


def view_rays(view: View, dtype: torch.dtype = torch.float32) -> RayBundle:
    """All rays of one view, row-major (index = row · W + col, row 0 at the top).

    Returns:
        RayBundle with ``origins (H·W, 3)`` (camera centre), ``directions (H·W, 3)``,
        ``camera_frames (H·W, 3, 3)`` = Mitsuba camera frames (z = −d, x = d × up), and
        ``stokes (H·W, C, 4)`` from ``view.stokes`` (None when the view has no image) and
        ``mask (H·W, C, 4)`` from ``view.mask`` (None when it is None).
    """
    c2w = torch.as_tensor(view.c2w).to(torch.float64)
    _check_size_fov(view.width, view.height, view.fov_x)
    _check_c2w(c2w, f"view {view.name!r}: c2w")
    intr = view.camera_intrinsics()
    _check_focal(intr)
    rows, cols = _pixel_grid(view.width, view.height)
    origins, d, frames = pixel_rays(c2w, intrinsics_vector(intr), rows, cols)
    stokes = None
    if view.stokes is not None:
        stokes = _image_of(view).reshape(view.height * view.width, -1, 4).to(dtype)
    mask = None if view.mask is None else view.mask.reshape(view.height * view.width, -1, 4)
    return RayBundle(
        origins.to(dtype).contiguous(),
        d.to(dtype).contiguous(),
        frames.to(dtype).contiguous(),
        stokes,
        mask,
    )


def _image_of(view: View) -> torch.Tensor:
    """``view.stokes`` as a tensor, checked to be ``(H, W, C, 4)``."""
    image = torch.as_tensor(view.stokes)
    if tuple(image.shape[:2]) != (view.height, view.width) or image.shape[-1] != 4:
        raise ValueError(
            f"view {view.name!r}: stokes has shape {tuple(image.shape)}, expected "
            f"({view.height}, {view.width}, C, 4)"
        )
    return image


def split_views(dataset: PolarDataset, split: str) -> list[View]:
    """The views of ``split``; a one-line ValueError when the dataset lacks it or it is empty."""
    if split not in dataset.splits:
        raise ValueError(
            f"split: {split!r} not in the dataset at {dataset.root} (has {sorted(dataset.splits)})"
        )
    views = dataset.splits[split]
    if not views:
        raise ValueError(f"split: {split!r} of the dataset at {dataset.root} has no views")
    return views


def split_rays(dataset: PolarDataset, split: str, dtype: torch.dtype = torch.float32) -> RayBundle:
    """All rays of a split, view-major: the rays of view 0 (row-major), then view 1, …

    Every ray and target is held at once (15 floats per ray besides the targets, copied):
    for tools and tests on small datasets. Training and rendering draw their rays from a
    :class:`SplitRays` instead (the same rays, made when drawn).

    ``mask`` is None when no view has one; otherwise views without a mask count as fully
    observed."""
    views = split_views(dataset, split)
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


def grid_offsets(sizes: torch.Tensor) -> torch.Tensor:
    """``(V, 2)`` int64 (rows, columns) of V pixel grids → ``(V + 1,)`` int64 offsets: grid
    v's cells are the flat indices ``offsets[v] … offsets[v + 1] − 1`` (grid-major, then
    row-major), the numbering of :class:`SplitRays`, :class:`DownscaledRays` and
    :class:`~nesp_s2l2.data.batches.ErrorTiles`."""
    counts = sizes[:, 0] * sizes[:, 1]
    return torch.cat((counts.new_zeros(1), counts.cumsum(0)))


def locate_in_grids(
    offsets: torch.Tensor, sizes: torch.Tensor, idx: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(N,)`` flat indices of :func:`grid_offsets`' numbering → ``(N,)`` int64 grid, row
    and column."""
    grid = torch.searchsorted(offsets, idx, right=True) - 1
    local = idx - offsets[grid]
    width = sizes[grid, 1]
    return grid, torch.div(local, width, rounding_mode="floor"), local % width


def _checked_indices(idx: torch.Tensor | slice, count: int, device, what: str) -> torch.Tensor:
    """``idx`` (an integer tensor or a slice of ``range(count)``) as int64 on ``device``;
    IndexError naming ``what`` (e.g. "split 'train': ray indices") when one is out of range."""
    if isinstance(idx, slice):
        idx = torch.arange(count, device=device)[idx]
    idx = idx.to(device=device, dtype=torch.int64)
    if idx.numel() and not (0 <= int(idx.min()) and int(idx.max()) < count):
        raise IndexError(f"{what} must be in [0, {count}), got {int(idx.min())} … {int(idx.max())}")
    return idx


class CameraTable:
    """The cameras of a list of views, stacked so that each ray looks its camera up.

    Attributes:
        c2w: ``(V, 3, 4)`` float64 OpenGL camera-to-world matrices (the top three rows).
        intrinsics: ``(V, 9)`` float64 :func:`intrinsics_vector` rows.
        sizes: ``(V, 2)`` int64 (height, width).
        offsets: ``(V + 1,)`` int64: view v's pixels are the flat indices
            ``offsets[v] … offsets[v + 1] − 1`` (view-major, row-major, as :func:`split_rays`).
    """

    def __init__(self, views: list[View]) -> None:
        if not views:
            raise ValueError("CameraTable: no views")
        intrinsics, poses = [], []
        for v in views:
            _check_size_fov(v.width, v.height, v.fov_x)
            c2w = torch.as_tensor(v.c2w)
            _check_c2w(c2w, f"view {v.name!r}: c2w")
            intr = v.camera_intrinsics()
            _check_focal(intr)
            intrinsics.append(intrinsics_vector(intr))
            poses.append(c2w[:3].to(device="cpu", dtype=torch.float64))
        self.c2w = torch.stack(poses)
        self.intrinsics = torch.stack(intrinsics)
        self.sizes = torch.tensor([[v.height, v.width] for v in views], dtype=torch.int64)
        self.offsets = grid_offsets(self.sizes)

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def to(self, device: torch.device | str) -> CameraTable:
        moved = object.__new__(CameraTable)
        for key in ("c2w", "intrinsics", "sizes", "offsets"):
            setattr(moved, key, getattr(self, key).to(device))
        return moved

    def locate(self, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(N,)`` flat pixel indices → ``(N,)`` int64 view, row and column."""
        return locate_in_grids(self.offsets, self.sizes, idx)

    def rays(
        self, view: torch.Tensor, row: torch.Tensor, col: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """float64 ``origins (N, 3)``, ``directions (N, 3)``, ``camera_frames (N, 3, 3)`` of
        pixels (``view``, ``row``, ``col``), each ``(N,)`` int64 (:func:`pixel_rays`)."""
        origins, d, frames = pixel_rays(
            self.c2w[view], self.intrinsics[view], row.to(torch.float64), col.to(torch.float64)
        )
        return origins, d, frames


class SplitRays:
    """A split's rays, made on demand: the flat index i (view-major, row-major, the order of
    :func:`split_rays`) is the ray of view v, pixel (row, col), made from the view's pose and
    intrinsics when it is drawn (:func:`pixel_rays`); its target is read from the view's own
    image. Nothing per pixel is held but the views' images and masks (not copied).

    Reading targets: when the views' images are consecutive slices of one tensor (as
    :func:`nesp_s2l2.data.training_set.stack_images` leaves a training split), a batch's
    targets are one gather from it; else one gather per view in the batch. Masks stored once
    per view (:func:`nesp_s2l2.data.training_set.compact_mask`) are read from a ``(V, C, 4)``
    table.

    Args:
        views: the views (one image size each; all with images, or none; the same number of
            colour channels).
        dtype: dtype of the rays and targets :meth:`index` returns.
        name: the split's name, for error messages.
    """

    def __init__(
        self, views: list[View], dtype: torch.dtype = torch.float32, name: str = "split"
    ) -> None:
        if not views:
            raise ValueError(f"split {name!r} has no views")
        self.views = list(views)
        self.dtype = dtype
        self.name = name
        self.cameras = CameraTable(self.views)
        self.has_targets = all(v.stokes is not None for v in self.views)
        images: list[torch.Tensor] = []
        masks: list[torch.Tensor | None] = []
        if self.has_targets:
            images = [_image_of(v) for v in self.views]
            channels = {int(im.shape[2]) for im in images}
            if len(channels) != 1:
                raise ValueError(
                    f"split {name!r}: its views have {sorted(channels)} colour channels, "
                    "expected one count"
                )
            masks = [v.mask for v in self.views]
        self._hold(images, masks)

    def _hold(self, images: list[torch.Tensor], masks: list[torch.Tensor | None]) -> None:
        """Keep the views' images and masks and the ways to read them (module docstring)."""
        self._images, self._masks = images, masks
        self._has_mask = any(m is not None for m in masks)
        self._stacked = _stacked(images, self.cameras.offsets.tolist())
        self._flat_images = [_flat(im) for im in images]
        self._flat_masks = [_flat(m) for m in masks]
        self._mask_table = None
        if self._has_mask and all(m is None or _per_view(m) for m in masks):
            c = int(images[0].shape[2])
            ones = torch.ones((c, 4), dtype=torch.bool, device=images[0].device)
            self._mask_table = torch.stack([ones if m is None else m[0, 0] for m in masks])

    @classmethod
    def of_split(
        cls, dataset: PolarDataset, split: str, dtype: torch.dtype = torch.float32
    ) -> SplitRays:
        """The rays of ``dataset``'s ``split`` (ValueError when it is missing or empty)."""
        return cls(split_views(dataset, split), dtype, split)

    def __len__(self) -> int:
        return len(self.cameras)

    @property
    def device(self) -> torch.device:
        return self.cameras.c2w.device

    @property
    def has_mask(self) -> bool:
        """Whether some view has a mask."""
        return self._has_mask

    def any_observed(self) -> bool:
        """Whether some target entry is observed (True without targets' masks)."""
        return not self._has_mask or any(m is None or bool(m.any()) for m in self._masks)

    def to(self, device: torch.device | str) -> SplitRays:
        """The same rays, their cameras and images on ``device`` (no copy where they are;
        stacked images stay stacked)."""
        moved = object.__new__(SplitRays)
        moved.views, moved.dtype, moved.name = self.views, self.dtype, self.name
        moved.has_targets = self.has_targets
        moved.cameras = self.cameras.to(device)
        if self._stacked is not None:
            stacked = self._stacked.to(device)
            offsets = self.cameras.offsets.tolist()
            images = [
                stacked[offsets[v] : offsets[v + 1]].view(im.shape)
                for v, im in enumerate(self._images)
            ]
        else:
            images = [im.to(device) for im in self._images]
        moved._hold(images, [None if m is None else m.to(device) for m in self._masks])
        return moved

    def index(self, idx: torch.Tensor | slice, targets: bool = True) -> RayBundle:
        """The rays (and, with ``targets``, the targets and masks) at flat indices ``idx``
        (an ``(N,)`` integer tensor or a slice), as ``RayBundle.index`` of
        :func:`split_rays`'s bundle would give them."""
        idx = _checked_indices(idx, len(self), self.device, f"split {self.name!r}: ray indices")
        view, row, col = self.cameras.locate(idx)
        origins, d, frames = self.cameras.rays(view, row, col)
        stokes = mask = None
        if targets and self.has_targets:
            stokes, mask = self._targets(idx, view, row, col)
        return RayBundle(
            origins.to(self.dtype), d.to(self.dtype), frames.to(self.dtype), stokes, mask
        )

    def _targets(
        self, idx: torch.Tensor, view: torch.Tensor, row: torch.Tensor, col: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``(N, C, 4)`` targets in ``dtype`` and ``(N, C, 4)`` bool mask (None when no view
        has one; a view without a mask is observed everywhere) of the flat indices ``idx``,
        pixels (``view``, ``row``, ``col``)."""
        stokes = None if self._stacked is None else self._stacked.index_select(0, idx)
        mask = None
        if self._mask_table is not None:
            mask = self._mask_table[view]
        if stokes is None or (self._has_mask and mask is None):
            looped, looped_mask = self._targets_per_view(view, row, col, stokes is None)
            stokes = looped if stokes is None else stokes
            mask = looped_mask if mask is None else mask
        return stokes.to(self.dtype), mask

    def _targets_per_view(
        self, view: torch.Tensor, row: torch.Tensor, col: torch.Tensor, images: bool
    ) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """:meth:`_targets` one gather per view in the batch (the rays sorted by view once):
        the targets when ``images``, the mask when some view has one."""
        n, c = view.shape[0], int(self._images[0].shape[2])
        order = torch.argsort(view)
        counts = torch.bincount(view, minlength=len(self._images)).tolist()
        pixel = row * self.cameras.sizes[view, 1] + col
        split = [t[order].split(counts) for t in (pixel, row, col)]
        parts, mask_parts = [], []
        for v, (p, r, k) in enumerate(zip(*split, strict=True)):
            if not counts[v]:
                continue
            if images:
                parts.append(_pixels(self._images[v], self._flat_images[v], p, r, k))
            if self._has_mask:
                m = self._masks[v]
                mask_parts.append(
                    torch.ones((counts[v], c, 4), dtype=torch.bool, device=self.device)
                    if m is None
                    else _pixels(m, self._flat_masks[v], p, r, k)
                )
        stokes = mask = None
        if images:
            stokes = torch.empty((n, c, 4), dtype=self._images[0].dtype, device=self.device)
            stokes[order] = torch.cat(parts)
        if self._has_mask:
            mask = torch.empty((n, c, 4), dtype=torch.bool, device=self.device)
            mask[order] = torch.cat(mask_parts)
        return stokes, mask


def _per_view(mask: torch.Tensor) -> bool:
    """Whether an ``(H, W, C, 4)`` mask is stored once per view (stride 0 over H and W)."""
    return mask.stride(0) == 0 and mask.stride(1) == 0


def _stacked(images: list[torch.Tensor], offsets: list[int]) -> torch.Tensor | None:
    """``(N, C, 4)``: the pixels of every image in one tensor, when the images are
    consecutive contiguous slices of one storage in view order (view v's pixels at
    ``offsets[v]``); None otherwise."""
    if not images:
        return None
    first = images[0]
    per_pixel = int(first.shape[2]) * 4
    storage = first.untyped_storage()
    for v, im in enumerate(images):
        if (
            not im.is_contiguous()
            or im.dtype != first.dtype
            or im.device != first.device
            or im.untyped_storage().data_ptr() != storage.data_ptr()
            or im.storage_offset() != first.storage_offset() + offsets[v] * per_pixel
        ):
            return None
    n = offsets[-1]
    if (first.storage_offset() + n * per_pixel) * first.element_size() > storage.nbytes():
        return None
    return first.as_strided((n, int(first.shape[2]), 4), (per_pixel, 4, 1))


def _flat(image: torch.Tensor | None) -> torch.Tensor | None:
    """An ``(H, W, C, 4)`` image as ``(H·W, C, 4)`` without a copy (contiguous images, masks
    stored once per pixel or once per view), or None where H and W do not fold."""
    if image is None:
        return None
    h, w = image.shape[:2]
    if image.stride(0) != image.stride(1) * w:
        return None
    return image.reshape(h * w, *image.shape[2:])


def _pixels(
    image: torch.Tensor,
    flat: torch.Tensor | None,
    pixel: torch.Tensor,
    row: torch.Tensor,
    col: torch.Tensor,
) -> torch.Tensor:
    """``(N, C, 4)``: ``image[row, col]`` of an ``(H, W, C, 4)`` image, by one
    ``index_select`` of the flat pixel indices ``pixel`` when it folds (``flat``)."""
    return image[row, col] if flat is None else flat.index_select(0, pixel)


class DownscaledRays:
    """A split's rays at 1/f of its views' resolution, made when drawn: view v's image
    box-filtered over blocks of f × f pixels (a last partial block of rows or columns is
    dropped, as ``F.avg_pool2d`` drops it), each block's ray through its centre — the ray of
    pixel (f·r + (f − 1)/2, f·c + (f − 1)/2) in the view's own pixel coordinates, so its pose
    and intrinsics are the view's (:func:`pixel_rays`). A block's target is the mean of its
    f² pixels' Stokes vectors (each in its own pixel's camera frame: neighbouring frames
    differ by the angle between neighbouring rays, about f pixels' worth), observed where
    all f² pixels are. Coarse-to-fine training draws from it first (``train.coarse_to_fine``).

    Flat index i: view-major, then block-row-major, as :class:`SplitRays`'s pixels.

    Args:
        rays: the split's full-resolution rays.
        factor: f ≥ 1 (1: the same rays and targets as ``rays``).
    """

    def __init__(self, rays: SplitRays, factor: int) -> None:
        factor = int(factor)
        if factor < 1:
            raise ValueError(f"factor: must be >= 1, got {factor}")
        sizes = rays.cameras.sizes
        if factor > int(sizes.min()):
            h, w = (int(x) for x in sizes[int(sizes.min(1).values.argmin())])
            raise ValueError(
                f"factor: {factor} is more than the smallest view's {w}x{h} pixels of split "
                f"{rays.name!r}"
            )
        self.rays, self.factor = rays, factor
        self.blocks = torch.div(sizes, factor, rounding_mode="floor")  # (V, 2) rows, columns
        self.offsets = grid_offsets(self.blocks)

    def __len__(self) -> int:
        return int(self.offsets[-1])

    @property
    def device(self) -> torch.device:
        return self.rays.device

    @property
    def has_targets(self) -> bool:
        return self.rays.has_targets

    def any_observed(self) -> bool:
        return self.rays.any_observed()

    def index(self, idx: torch.Tensor | slice, targets: bool = True) -> RayBundle:
        """The block rays (and, with ``targets``, their box-filtered targets and masks) at
        flat block indices ``idx`` (an ``(N,)`` integer tensor or a slice)."""
        f = self.factor
        what = f"split {self.rays.name!r} at 1/{f}: block indices"
        idx = _checked_indices(idx, len(self), self.device, what)
        offsets, blocks = self.offsets.to(self.device), self.blocks.to(self.device)
        view, block_row, block_col = locate_in_grids(offsets, blocks, idx)
        cameras = self.rays.cameras
        centre = 0.5 * (f - 1)
        origins, d, frames = pixel_rays(
            cameras.c2w[view],
            cameras.intrinsics[view],
            (f * block_row).to(torch.float64) + centre,
            (f * block_col).to(torch.float64) + centre,
        )
        dtype = self.rays.dtype
        stokes = mask = None
        if targets and self.has_targets:
            stokes, mask = self._targets(view, block_row, block_col)
        return RayBundle(origins.to(dtype), d.to(dtype), frames.to(dtype), stokes, mask)

    def _targets(
        self, view: torch.Tensor, block_row: torch.Tensor, block_col: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``(N, C, 4)`` the mean of each block's f² pixels' targets, ``(N, C, 4)`` bool
        observed where all of them are (None when the split has no masks)."""
        f, n = self.factor, view.shape[0]
        step = torch.arange(f, device=self.device)
        rows = (f * block_row)[:, None, None] + step[None, :, None]  # (N, f, 1)
        cols = (f * block_col)[:, None, None] + step[None, None, :]  # (N, 1, f)
        rows, cols = (t.expand(n, f, f).reshape(-1) for t in (rows, cols))
        views = view.repeat_interleave(f * f)
        cameras = self.rays.cameras
        width = cameras.sizes.to(self.device)[views, 1]
        flat = cameras.offsets.to(self.device)[views] + rows * width + cols
        stokes, mask = self.rays._targets(flat, views, rows, cols)
        stokes = stokes.unflatten(0, (n, f * f))
        if mask is None:
            return stokes.mean(1), None
        mask = mask.unflatten(0, (n, f * f))
        zero = torch.zeros((), dtype=stokes.dtype, device=stokes.device)
        # unobserved pixels may hold anything (NaN): they do not enter the mean
        mean = torch.where(mask, stokes, zero).sum(1) / f**2
        return mean, mask.all(1)
