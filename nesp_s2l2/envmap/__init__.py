"""Polarized environment maps: formats, frame-free spherical resampling, PSH baseline.

Public API (docs/conventions.md, "Interfaces other code relies on"):

- :func:`grid` ``(fmt, res)`` → ``(dirs, frames)`` for ``"equirect"`` and ``"cubemap"``;
  :class:`PerspectiveCamera` for perspective views;
- :func:`resample` ``(image, src_fmt, dst_fmt, dst_res, method, ...)`` with methods
  ``"frame"`` (``frame_field``), ``"s2l2"``, ``"s2l2_renorm"``, ``"psh"`` (``order``);
- :func:`load_polarsh` for PSH-style files; :func:`read_envmap` / :func:`write_envmap` for
  Stokes EXRs (cubemaps as the 3×4 cross);
- :func:`rayleigh_sky` (re-exported from :mod:`nesp_s2l2.sky`) and :func:`sky_map`, an exact
  analytic source on any grid.
"""

from nesp_s2l2.envmap.grids import (
    CUBE_FACES,
    FORMATS,
    PerspectiveCamera,
    frame_field,
    grid,
    grid_shape,
    pixel_solid_angles,
)
from nesp_s2l2.envmap.io import (
    cross_to_cube,
    cube_to_cross,
    load_polarsh,
    read_envmap,
    save_polarsh,
    write_envmap,
)
from nesp_s2l2.envmap.resample import (
    FRAME_FIELDS,
    METHODS,
    polarizer_intensity,
    resample,
)
from nesp_s2l2.envmap.sources import sky_map
from nesp_s2l2.sky import rayleigh_sky

__all__ = [
    "CUBE_FACES",
    "FORMATS",
    "FRAME_FIELDS",
    "METHODS",
    "PerspectiveCamera",
    "cross_to_cube",
    "cube_to_cross",
    "frame_field",
    "grid",
    "grid_shape",
    "load_polarsh",
    "pixel_solid_angles",
    "polarizer_intensity",
    "rayleigh_sky",
    "read_envmap",
    "resample",
    "save_polarsh",
    "sky_map",
    "write_envmap",
]
