"""Plain-tensor containers that flow from datasets to samplers, fields and metrics.

Conventions (docs/conventions.md): ``directions`` are camera ray directions d, from the
camera INTO the scene (unit); light propagates along −d. ``camera_frames`` are Mitsuba's
camera Stokes frames (columns x, y, z with z = −d, x = normalize(d × up_cam)), exactly the
frames the dataset's Stokes targets are expressed in. Colour channels C are R, G, B (or one
per wavelength) in the order of the dataset's ``channels`` list.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch


@dataclass
class RayBundle:
    """A flat batch of rays with their targets.

    Attributes:
        origins: ``(N, 3)`` ray origins (camera centres), world space.
        directions: ``(N, 3)`` unit camera ray directions d (into the scene).
        camera_frames: ``(N, 3, 3)`` Mitsuba camera frames (z = −d) of the rays.
        stokes: ``(N, C, 4)`` target Stokes vectors in ``camera_frames``, or None.
    """

    origins: torch.Tensor
    directions: torch.Tensor
    camera_frames: torch.Tensor
    stokes: torch.Tensor | None = None

    def __len__(self) -> int:
        return int(self.origins.shape[0])

    def index(self, idx: torch.Tensor | slice) -> RayBundle:
        """The sub-bundle at ``idx`` (an index tensor or a slice along N)."""
        return RayBundle(
            self.origins[idx],
            self.directions[idx],
            self.camera_frames[idx],
            None if self.stokes is None else self.stokes[idx],
        )

    def to(self, device: torch.device | str, dtype: torch.dtype | None = None) -> RayBundle:
        def move(t: torch.Tensor | None) -> torch.Tensor | None:
            return None if t is None else t.to(device=device, dtype=dtype or t.dtype)

        return RayBundle(
            move(self.origins), move(self.directions), move(self.camera_frames), move(self.stokes)
        )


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
    """

    name: str
    c2w: torch.Tensor
    width: int
    height: int
    fov_x: float
    stokes: torch.Tensor | None = None


@dataclass
class PolarDataset:
    """A polarimetric multi-view dataset, split into train / val / test views.

    Attributes:
        root: folder it was read from.
        channels: colour channel names, e.g. ``["R", "G", "B"]``.
        splits: split name → list of views.
        scene_bbox: ``(2, 3)`` world-space min/max corners that contain the scene content.
        meta: everything else transforms.json said (world pose, Mitsuba variant, ...).
    """

    root: str
    channels: list[str]
    splits: dict[str, list[View]]
    scene_bbox: torch.Tensor
    meta: dict = field(default_factory=dict)
