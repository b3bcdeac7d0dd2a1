"""Rendering views of one loaded scene: the sensor pose is updated per view, never reloaded.

Colour datasets get R, G, B Stokes images from Mitsuba's ``stokes`` integrator; spectral ones
(``render.spectral``) one Stokes image per wavelength band from
:func:`data_gen.spectral.band_stokes_integrator`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from data_gen.cameras import mitsuba_to_world
from data_gen.config import DatasetConfig
from data_gen.scene import SENSOR_ID, content_bbox, scene_dict
from data_gen.spectral import band_stokes, band_stokes_integrator
from data_gen.variant import set_variant
from nesp_s2l2.data.spectral import band_name

__all__ = ["ViewRenderer", "COLOURS"]

COLOURS = ("R", "G", "B")


class ViewRenderer:
    """One Mitsuba scene (loaded once) rendered from any camera pose.

    Args:
        cfg: the dataset config.
        width, height, spp: film size and samples per pixel.
        variant: a polarized Mitsuba variant (activated here).
        world_rotation: ``(3, 3)`` world pose applied to the whole scene.
        first_c2w: ``(4, 4)`` OpenGL pose the sensor is created at.
    """

    def __init__(
        self,
        cfg: DatasetConfig,
        width: int,
        height: int,
        spp: int,
        variant: str,
        world_rotation: np.ndarray,
        first_c2w: np.ndarray,
    ) -> None:
        self.mitsuba_version = set_variant(variant)
        import mitsuba as mi

        self._mi = mi
        self.variant = variant
        self.width, self.height, self.spp = int(width), int(height), int(spp)
        scene = scene_dict(cfg, width, height, spp, world_rotation, first_c2w)
        spectral = cfg.render.spectral
        self.bands_nm = None if spectral is None else list(spectral.bands_nm)
        if spectral is not None:
            if "spectral" not in variant:
                raise ValueError(f"render.spectral needs a spectral Mitsuba variant, got {variant}")
            scene["integrator"] = band_stokes_integrator(
                spectral.bands_nm, spectral.bandwidth_nm, cfg.render.max_depth
            )
        self.scene = mi.load_dict(scene)
        self._params = mi.traverse(self.scene)
        self._key = f"{SENSOR_ID}.to_world"
        if self._key not in self._params:
            raise RuntimeError(f"scene parameters lack {self._key!r}")
        self._transform = mi.ScalarTransform4f if variant.startswith("scalar") else mi.Transform4f
        names = ["R", "G", "B", *self.scene.integrator().aov_names()]
        self._channel_index = {name: i for i, name in enumerate(names)}
        missing = [
            f"S{k}.{c}"
            for k in range(4)
            for c in self.channels
            if f"S{k}.{c}" not in self._channel_index
        ]
        if missing:
            raise RuntimeError(f"the stokes integrator did not produce channels {missing}")
        self.scene_bbox = content_bbox(self.scene, cfg, world_rotation)

    @property
    def channels(self) -> list[str]:
        """The colour channels of :meth:`render`: R, G, B, or the band names (nm)."""
        return list(COLOURS) if self.bands_nm is None else [band_name(b) for b in self.bands_nm]

    @property
    def sensor(self) -> Any:
        return self.scene.sensors()[0]

    def set_pose(self, c2w: np.ndarray) -> None:
        """Move the sensor to an OpenGL camera-to-world pose (4, 4)."""
        self._params[self._key] = self._transform(mitsuba_to_world(c2w).tolist())
        self._params.update()

    def render(self, c2w: np.ndarray, seed: int, spp: int | None = None) -> np.ndarray:
        """``(H, W, C, 4)`` float32 Stokes image (Mitsuba camera frame, row 0 at the top),
        colours :attr:`channels` (R, G, B or the bands), picked from the film's channels BY
        NAME; ``spp`` samples per pixel (default: the renderer's)."""
        self.set_pose(c2w)
        spp = self.spp if spp is None else int(spp)
        image = np.array(self._mi.render(self.scene, seed=int(seed), spp=spp))
        if image.shape[-1] != len(self._channel_index):
            raise RuntimeError(
                f"render returned {image.shape[-1]} channels, expected {len(self._channel_index)}"
            )
        if self.bands_nm is not None:
            named = {n: image[:, :, i] for n, i in self._channel_index.items()}
            return band_stokes(named, self.bands_nm)
        idx = [[self._channel_index[f"S{k}.{c}"] for k in range(4)] for c in COLOURS]
        return np.ascontiguousarray(image[:, :, np.asarray(idx)], dtype=np.float32)
