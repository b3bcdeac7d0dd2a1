"""Plain-tensor containers that flow from datasets to samplers, fields and metrics.

Conventions (docs/conventions.md): ``directions`` are camera ray directions d, from the
camera INTO the scene (unit); light propagates along −d. ``camera_frames`` are Mitsuba's
camera Stokes frames (columns x, y, z with z = −d, x = normalize(d × up_cam)), exactly the
frames the dataset's Stokes targets are expressed in. Colour channels C are R, G, B (or one
per wavelength) in the order of the dataset's ``channels`` list.

Masks (``(H, W, C, 4)`` per view, ``(N, C, 4)`` per ray, bool, True = observed) say which
Stokes components of a target carry information: a division-of-focal-plane polarization
camera never observes s3, and a saturated pixel observes nothing (:mod:`nesp_s2l2.data.dofp`).
None means everything is observed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import torch

SPLITS = ("train", "val", "test")
STOKES_FRAME = "mitsuba_camera"  # the Stokes frame of every dataset's images
MONO = "mono"  # channel name of one-colour files (s0..s3 without a colour suffix)
# Frame keys naming a view's image: file_path (every layout), raw_file_path (the simulated
# raw mosaic that nesp-datagen writes next to the clean EXR with capture.kind: dofp).
IMAGE_KEYS = ("file_path", "raw_file_path")


@dataclass
class RayBundle:
    """A flat batch of rays with their targets.

    Attributes:
        origins: ``(N, 3)`` ray origins (camera centres), world space.
        directions: ``(N, 3)`` unit camera ray directions d (into the scene).
        camera_frames: ``(N, 3, 3)`` Mitsuba camera frames (z = −d) of the rays.
        stokes: ``(N, C, 4)`` target Stokes vectors in ``camera_frames``, or None.
        mask: ``(N, C, 4)`` bool, True where ``stokes`` is observed, or None (all observed).
    """

    origins: torch.Tensor
    directions: torch.Tensor
    camera_frames: torch.Tensor
    stokes: torch.Tensor | None = None
    mask: torch.Tensor | None = None

    def __len__(self) -> int:
        return int(self.origins.shape[0])

    @property
    def device(self) -> torch.device:
        return self.origins.device

    @property
    def has_targets(self) -> bool:
        return self.stokes is not None

    def any_observed(self) -> bool:
        """Whether some target entry is observed (True without a mask)."""
        return self.mask is None or bool(self.mask.any())

    def index(self, idx: torch.Tensor | slice) -> RayBundle:
        """The sub-bundle at ``idx`` (an index tensor or a slice along N)."""
        return RayBundle(
            self.origins[idx],
            self.directions[idx],
            self.camera_frames[idx],
            None if self.stokes is None else self.stokes[idx],
            None if self.mask is None else self.mask[idx],
        )

    def to(self, device: torch.device | str, dtype: torch.dtype | None = None) -> RayBundle:
        def move(t: torch.Tensor | None) -> torch.Tensor | None:
            return None if t is None else t.to(device=device, dtype=dtype or t.dtype)

        return RayBundle(
            move(self.origins),
            move(self.directions),
            move(self.camera_frames),
            move(self.stokes),
            None if self.mask is None else self.mask.to(device=device),
        )


class RaySource(Protocol):
    """Rays numbered 0 … N − 1 that a batch or a render chunk draws from: a
    :class:`RayBundle` holding them all, or :class:`nesp_s2l2.data.rays.SplitRays` making
    them when drawn."""

    @property
    def device(self) -> torch.device: ...

    @property
    def has_targets(self) -> bool: ...

    def __len__(self) -> int: ...

    def any_observed(self) -> bool: ...

    def index(self, idx: torch.Tensor | slice) -> RayBundle: ...


@dataclass
class Intrinsics:
    """Pinhole camera intrinsics in pixels, with OpenCV's lens distortion.

    COLMAP / nerfstudio conventions: pixel (row, col) has its centre at image coordinates
    (u, v) = (col + 0.5, row + 0.5) (the image's top-left corner is (0, 0)); its normalized
    distorted coordinates are x_d = (u − cx) / fl_x (right), y_d = (v − cy) / fl_y (DOWN).
    OpenCV's model maps undistorted (x, y) to them: with r² = x² + y², radial
    1 + k1 r² + k2 r⁴ + k3 r⁶,
    x_d = x · radial + 2 p1 x y + p2 (r² + 2 x²),  y_d = y · radial + p1 (r² + 2 y²) + 2 p2 x y.
    The camera ray through (x, y) is (x, −y, −1) in OpenGL camera axes.
    """

    fl_x: float
    fl_y: float
    cx: float
    cy: float
    k1: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    p1: float = 0.0
    p2: float = 0.0

    @classmethod
    def from_fov(cls, width: int, height: int, fov_x: float) -> Intrinsics:
        """Square pixels, principal point at the image centre, horizontal field of view
        ``fov_x`` radians (Mitsuba's perspective sensor; Blender's ``camera_angle_x``)."""
        focal = 0.5 * width / math.tan(0.5 * fov_x)
        return cls(focal, focal, 0.5 * width, 0.5 * height)

    @property
    def distortion(self) -> tuple[float, float, float, float, float]:
        """(k1, k2, k3, p1, p2)."""
        return (self.k1, self.k2, self.k3, self.p1, self.p2)

    @property
    def distorted(self) -> bool:
        return any(c != 0.0 for c in self.distortion)

    def fov_x(self, width: int) -> float:
        """Horizontal field of view (radians) of an undistorted, centred ``width``-pixel image."""
        return 2.0 * math.atan(0.5 * width / self.fl_x)


@dataclass
class View:
    """One camera view of a dataset.

    Attributes:
        name: file stem of the view (e.g. ``"test_003"``).
        c2w: ``(4, 4)`` camera-to-world matrix in the OpenGL/Blender convention
            (camera looks along −z_cam, up is +y_cam), as stored in transforms.json.
        width, height: image size in pixels.
        fov_x: horizontal field of view in radians.
        stokes: ``(H, W, C, 4)`` Stokes image in the Mitsuba camera frame, row 0 at the top,
            or None for a camera without an image (e.g. a render path).
        intrinsics: focal lengths, principal point and distortion; None = square pixels,
            centred principal point, ``fov_x`` (:meth:`camera_intrinsics`).
        mask: ``(H, W, C, 4)`` bool, True where ``stokes`` is observed, or None (all observed).
        object_mask: ``(H, W)`` bool, True on the captured object (a real capture's object
            mask, e.g. ``masks/`` of the ``angles`` format, for measuring inside the object),
            or None. It says where the object is, not what is observed (that is ``mask``).
        reference_aolp: ``(H, W)`` float32, a capture's own AoLP map in radians in [0, π),
            in our camera frame (from x towards y; e.g. ``params/AoLP/`` of the ``angles``
            format), for comparing a prediction's AoLP with it; or None.
    """

    name: str
    c2w: torch.Tensor
    width: int
    height: int
    fov_x: float
    stokes: torch.Tensor | None = None
    intrinsics: Intrinsics | None = None
    mask: torch.Tensor | None = None
    object_mask: torch.Tensor | None = None
    reference_aolp: torch.Tensor | None = None

    def _check_pixel_map(self, name: str, dtype: torch.dtype) -> None:
        """ValueError unless the attribute ``name`` is None or a ``dtype`` tensor (H, W)."""
        value = getattr(self, name)
        if value is not None and (
            value.dtype != dtype or tuple(value.shape) != (self.height, self.width)
        ):
            raise ValueError(
                f"view {self.name!r}: {name} must be a {str(dtype).removeprefix('torch.')} "
                f"tensor (H, W) = "
                f"{(self.height, self.width)}, got {value.dtype} {tuple(value.shape)}"
            )

    def __post_init__(self) -> None:
        self._check_pixel_map("reference_aolp", torch.float32)
        self._check_pixel_map("object_mask", torch.bool)
        if self.mask is None:
            return
        shape = tuple(self.mask.shape)
        expected = (
            (self.height, self.width, None, 4) if self.stokes is None else tuple(self.stokes.shape)
        )
        if (
            self.mask.dtype != torch.bool
            or len(shape) != 4
            or any(e is not None and e != m for e, m in zip(expected, shape, strict=True))
        ):
            raise ValueError(
                f"view {self.name!r}: mask must be a bool tensor shaped like its Stokes image "
                f"{expected} (H, W, C, 4), got {self.mask.dtype} {shape}"
            )

    def camera_intrinsics(self) -> Intrinsics:
        """``intrinsics``, or the centred pinhole of ``fov_x`` when it is None."""
        if self.intrinsics is not None:
            return self.intrinsics
        return Intrinsics.from_fov(self.width, self.height, self.fov_x)


@dataclass
class PolarDataset:
    """A polarimetric multi-view dataset, split into train / val / test views.

    Attributes:
        root: folder it was read from.
        channels: colour channel names, e.g. ``["R", "G", "B"]``.
        splits: split name → list of views.
        scene_bbox: ``(2, 3)`` world-space min/max corners that contain the scene content.
        meta: everything else transforms.json said (world pose, Mitsuba variant, ...).
        wavelengths_nm: band centres (nm) of the channels of a spectral dataset (one channel
            per wavelength, named by it: :mod:`nesp_s2l2.data.spectral`), else None.
    """

    root: str
    channels: list[str]
    splits: dict[str, list[View]]
    scene_bbox: torch.Tensor
    meta: dict = field(default_factory=dict)
    wavelengths_nm: list[float] | None = None
