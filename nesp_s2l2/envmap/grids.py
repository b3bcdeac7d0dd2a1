"""Spherical image formats: per-pixel directions, frame fields, and the inverse maps.

Conventions (docs/conventions.md, "Frame fields"). World up is +z. ``dirs`` are unit
VIEWING directions from the map's centre outward; light propagates along ``-dirs``, so every
frame has z = ``-dirs``. Images are ``(*grid, C, 4)`` Stokes arrays in the format's frames.

- ``equirect`` (``res`` = height H, width W = 2H): pixel (i, j) looks along
  θ = (i + ½)π/H, φ = −π + (j + ½)2π/W, dirs = (sinθcosφ, sinθsinφ, cosθ) (row 0 nearest +z,
  column 0 nearest φ = −π); frames = θφ frame at the propagation direction −dirs.
- ``cubemap`` (``res`` = face size n): ``(6, n, n)`` in the PSH code's face order up (+z),
  left (−x), front (+y), right (+x), back (−y), down (−z); each face a 90° Mitsuba perspective
  camera at the centre looking along its axis with camera up +z (side faces), −y (up), +y
  (down); row 0 at the top of each face image, columns growing to the camera's right
  (= forward × up). frames = those cameras' Mitsuba camera frames.
- perspective views (:class:`PerspectiveCamera`): a Mitsuba perspective camera at the centre;
  frames = its camera frame.

Each format also maps arbitrary directions back to continuous pixel coordinates (for
backward-mapping resampling) and knows its frame field at arbitrary directions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from nesp_s2l2.frames import camera_frame, duff_frame, theta_phi_frame

__all__ = [
    "FORMATS",
    "CUBE_FACES",
    "CUBE_FORWARD",
    "CUBE_UP",
    "PerspectiveCamera",
    "grid",
    "grid_shape",
    "frame_field",
    "pixel_solid_angles",
]

FORMATS = ("equirect", "cubemap")

CUBE_FACES = ("up", "left", "front", "right", "back", "down")
#: Face camera forward directions (world x, y, z = right, front, up), PSH face order.
CUBE_FORWARD = torch.tensor(
    [[0, 0, 1], [-1, 0, 0], [0, 1, 0], [1, 0, 0], [0, -1, 0], [0, 0, -1]], dtype=torch.float64
)
#: Face camera up vectors.
CUBE_UP = torch.tensor(
    [[0, -1, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 1, 0]], dtype=torch.float64
)
#: Face camera right vectors, forward × up (Mitsuba's image x axis, camera-frame x).
CUBE_RIGHT = torch.linalg.cross(CUBE_FORWARD, CUBE_UP, dim=-1)


@dataclass(frozen=True)
class PerspectiveCamera:
    """A Mitsuba perspective camera at the map's centre (a destination format).

    Args:
        forward: ``(3,)`` viewing direction of the image centre.
        up: ``(3,)`` camera up vector (not parallel to ``forward``).
        fov_deg: field of view along the image width (Mitsuba ``fov_axis="x"``), degrees.
        width, height: image size in pixels.
    """

    forward: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = 90.0
    width: int = 64
    height: int = 64

    def __post_init__(self) -> None:
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"fov_deg: must lie in (0, 180), got {self.fov_deg}")
        if self.width < 1 or self.height < 1:
            raise ValueError(f"width, height: must be >= 1, got {self.width}x{self.height}")
        f = torch.tensor(self.forward, dtype=torch.float64)
        u = torch.tensor(self.up, dtype=torch.float64)
        if f.shape != (3,) or u.shape != (3,) or float(f.norm()) == 0:
            raise ValueError(f"forward, up: need two 3-vectors, got {self.forward}, {self.up}")
        if float(torch.linalg.cross(f / f.norm(), u, dim=-1).norm()) < 1e-9:
            raise ValueError(f"up: parallel to forward ({self.up} vs {self.forward})")

    def basis(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(forward, right, up) orthonormal ``(3,)`` float64 vectors, right = forward × up."""
        f = torch.tensor(self.forward, dtype=torch.float64)
        f = f / f.norm()
        right = torch.linalg.cross(f, torch.tensor(self.up, dtype=torch.float64), dim=-1)
        right = right / right.norm()
        up = torch.linalg.cross(right, f, dim=-1)
        return f, right, up

    def grid(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(dirs (H, W, 3), frames (H, W, 3, 3))``, row 0 at the top."""
        f, right, up = self.basis()
        half_w = math.tan(math.radians(self.fov_deg) / 2)
        half_h = half_w * self.height / self.width
        a = (2 * (torch.arange(self.width, dtype=torch.float64) + 0.5) / self.width - 1) * half_w
        b = (1 - 2 * (torch.arange(self.height, dtype=torch.float64) + 0.5) / self.height) * half_h
        d = f + a[None, :, None] * right + b[:, None, None] * up
        d = d / torch.linalg.vector_norm(d, dim=-1, keepdim=True)
        return d, camera_frame(d, up.expand_as(d), validate=False)


def _check_res(res: int) -> int:
    if isinstance(res, bool) or not isinstance(res, int) or res < 1:
        raise ValueError(f"res: must be a positive integer, got {res!r}")
    return res


def _check_fmt(fmt: str) -> str:
    if fmt not in FORMATS:
        raise ValueError(f"fmt: unknown format {fmt!r}; expected one of {FORMATS}")
    return fmt


def grid_shape(fmt: str, res: int) -> tuple[int, ...]:
    """Pixel-grid shape of a format: ``(res, 2·res)`` or ``(6, res, res)``."""
    _check_fmt(fmt)
    _check_res(res)
    return (res, 2 * res) if fmt == "equirect" else (6, res, res)


def equirect_directions(res: int) -> torch.Tensor:
    """``(res, 2·res, 3)`` viewing directions of the equirect pixel centres."""
    theta = (torch.arange(res, dtype=torch.float64) + 0.5) * math.pi / res
    phi = -math.pi + (torch.arange(2 * res, dtype=torch.float64) + 0.5) * math.pi / res
    st, ct = torch.sin(theta)[:, None], torch.cos(theta)[:, None]
    return torch.stack((st * torch.cos(phi), st * torch.sin(phi), ct.expand(res, 2 * res)), dim=-1)


def cube_face_coords(res: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Face-plane coordinates (a, b) ∈ (−1, 1) of the pixel centres: ``(res,)`` each.

    Column j sits at a = 2(j + ½)/n − 1 (towards the camera's right), row i at
    b = 1 − 2(i + ½)/n (towards its up).
    """
    k = (torch.arange(res, dtype=torch.float64) + 0.5) * 2 / res
    return k - 1, 1 - k


def cubemap_directions(res: int) -> torch.Tensor:
    """``(6, res, res, 3)`` viewing directions of the cubemap pixel centres."""
    a, b = cube_face_coords(res)
    d = (
        CUBE_FORWARD[:, None, None, :]
        + a[None, None, :, None] * CUBE_RIGHT[:, None, None, :]
        + b[None, :, None, None] * CUBE_UP[:, None, None, :]
    )
    return d / torch.linalg.vector_norm(d, dim=-1, keepdim=True)


def grid(fmt: str, res: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-pixel viewing directions and Stokes frames of a spherical image format.

    Args:
        fmt: ``"equirect"`` or ``"cubemap"`` (module docstring).
        res: equirect height (width 2·res) or cubemap face size.

    Returns:
        ``(dirs, frames)``: ``(*grid, 3)`` unit viewing directions and ``(*grid, 3, 3)``
        frames (columns x, y, z; z = −dirs), float64. ``*grid`` = ``grid_shape(fmt, res)``.
    """
    _check_fmt(fmt)
    _check_res(res)
    if fmt == "equirect":
        d = equirect_directions(res)
    else:
        d = cubemap_directions(res)
    return d, frame_field(fmt, -d)


def cube_face_of(d: torch.Tensor) -> torch.Tensor:
    """Index (PSH order) of the cube face a viewing direction ``(..., 3)`` falls on: ``(...)``."""
    return (d @ CUBE_FORWARD.to(d).T).argmax(-1)


def frame_field(field: str, z: torch.Tensor) -> torch.Tensor:
    """A named frame field evaluated at propagation directions ``z`` ``(..., 3)``.

    ``"equirect"`` and ``"theta_phi"``: θφ frame; ``"cubemap"``: the Mitsuba camera frame of
    the face that the viewing direction −z falls on; ``"duff"``: Duff et al.'s frame.

    Returns:
        ``(..., 3, 3)`` frames (columns x, y, z).
    """
    if field in ("equirect", "theta_phi"):
        return theta_phi_frame(z, validate=False)
    if field == "duff":
        return duff_frame(z, validate=False)
    if field == "cubemap":
        face = cube_face_of(-z)
        return camera_frame(-z, CUBE_UP.to(z)[face], validate=False)
    raise ValueError(
        f"frame field {field!r} unknown; expected 'equirect', 'cubemap', 'theta_phi' or 'duff'"
    )


def _cube_pixel_solid_angles(res: int) -> torch.Tensor:
    """Exact solid angles of one face's pixels, ``(res, res)`` (same for every face)."""
    edges = torch.linspace(-1, 1, res + 1, dtype=torch.float64)

    def corner(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        return torch.atan2(x * y, torch.sqrt(x * x + y * y + 1))

    x, y = edges[None, :], edges[:, None]
    c = corner(x, y)
    return c[1:, 1:] - c[1:, :-1] - c[:-1, 1:] + c[:-1, :-1]


def pixel_solid_angles(fmt: str, res: int) -> torch.Tensor:
    """Exact solid angle of every pixel, ``grid_shape(fmt, res)``; they sum to 4π."""
    _check_fmt(fmt)
    _check_res(res)
    if fmt == "equirect":
        edges = torch.arange(res + 1, dtype=torch.float64) * math.pi / res
        band = torch.cos(edges[:-1]) - torch.cos(edges[1:])
        return (band * math.pi / res)[:, None].expand(res, 2 * res).clone()
    return _cube_pixel_solid_angles(res).expand(6, res, res).clone()
