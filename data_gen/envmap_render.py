"""Mitsuba-rendered polarized environment maps (the rendered source of the env-map figures).

Renders, from one point inside a scene, the six 90° faces of a cubemap in the PSH face
conventions (``nesp_s2l2.envmap.grid("cubemap", n)``: forward/up per face) and any extra
perspective views, with Mitsuba's ``stokes`` integrator through :class:`ViewRenderer`. The
Stokes parameters come out in each camera's Mitsuba frame, which is exactly the cubemap frame
field. Mitsuba 3 has no spherical (equirect) sensor, so equirect maps of the scene are made by
resampling the cube.

The scene is the ``gallery`` preset (plastic, gold, glass, rough metals under an area light)
inside the polarizing dome of the ``tiny`` preset, so that the background is strongly
linearly polarized in every direction — what makes frame-field artifacts visible.

:func:`load_or_render` caches ``cube_<res>_spp<spp>.exr`` (3×4 cross, S0.R … S3.B) and
``views<n>_<res>_spp<spp>.npz`` (the :data:`SEAM_VIEWS` at the same size) in a folder;
``scripts/envmap_mitsuba.py`` is its command line.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np
import yaml
from tqdm.auto import tqdm

from data_gen.cli import resolve_config
from data_gen.config import parse_config
from data_gen.render import ViewRenderer
from data_gen.variant import choose_variant
from nesp_s2l2.data.poses import look_at
from nesp_s2l2.envmap import PerspectiveCamera, read_envmap, write_envmap
from nesp_s2l2.envmap.grids import CUBE_FORWARD, CUBE_UP
from nesp_s2l2.io.atomic import atomic_path

__all__ = [
    "CENTRE",
    "SEAM_VIEWS",
    "scene_config",
    "render_cubemap",
    "render_views",
    "load_or_render",
]

#: World position of the cubemap's centre (and of every view), inside the gallery.
CENTRE = (0.0, 0.0, 1.4)

#: Views for the independent check: across a vertical seam, across the up/side seam, a cube
#: corner below the horizon, and one looking at the zenith (the θφ frame field's pole).
SEAM_VIEWS = (
    PerspectiveCamera(forward=(1.0, 1.0, 0.15), up=(0.0, 0.0, 1.0), fov_deg=60.0),
    PerspectiveCamera(forward=(-1.0, 0.25, 1.0), up=(0.0, 0.0, 1.0), fov_deg=60.0),
    PerspectiveCamera(forward=(1.0, -1.0, -0.8), up=(0.0, 0.0, 1.0), fov_deg=60.0),
    PerspectiveCamera(forward=(0.2, 0.1, 1.0), up=(0.0, 1.0, 0.0), fov_deg=60.0),
)


def scene_config(res: int, spp: int, fov_deg: float = 90.0) -> dict:
    """The gallery scene plus the polarizing dome, as a data_gen config mapping."""
    gallery = yaml.safe_load(resolve_config("gallery").read_text())
    tiny = yaml.safe_load(resolve_config("tiny").read_text())
    cfg = copy.deepcopy(gallery)
    cfg["name"] = "envmap_gallery"
    cfg["render"].update(width=res, height=res, spp=spp, fov_deg=fov_deg)
    cfg["materials"]["sky_polarizer"] = tiny["materials"]["sky_polarizer"]
    cfg["objects"].append(next(o for o in tiny["objects"] if o["name"] == "dome"))
    return cfg


def _renderer(cfg_dict: dict, width: int, height: int, spp: int) -> ViewRenderer:
    cfg = parse_config(cfg_dict, source="envmap_render")
    variant, _ = choose_variant("auto")
    return ViewRenderer(cfg, width, height, spp, variant, np.eye(3), np.eye(4))


def _c2w(forward: tuple[float, ...], up: tuple[float, ...]) -> np.ndarray:
    """``(4, 4)`` OpenGL pose at :data:`CENTRE` looking along ``forward``."""
    eye = np.asarray(CENTRE, dtype=np.float64)
    return look_at(eye, eye + np.asarray(forward, dtype=np.float64), np.asarray(up))


def render_cubemap(res: int, spp: int, seed: int = 0) -> tuple[np.ndarray, str]:
    """``(6, res, res, 3, 4)`` float32 cubemap of the scene, and the Mitsuba variant used."""
    renderer = _renderer(scene_config(res, spp), res, res, spp)
    faces = [
        renderer.render(_c2w(tuple(CUBE_FORWARD[f].tolist()), tuple(CUBE_UP[f].tolist())), seed + f)
        for f in tqdm(range(6), desc="cube faces", leave=False)
    ]
    return np.stack(faces), renderer.variant


def render_views(cameras: list[PerspectiveCamera], spp: int, seed: int = 100) -> list[np.ndarray]:
    """Mitsuba renders of perspective cameras at :data:`CENTRE`: ``(H, W, 3, 4)`` each."""
    out = []
    for i, cam in enumerate(tqdm(cameras, desc="views", leave=False)):
        cfg = scene_config(cam.width, spp, cam.fov_deg)
        renderer = _renderer(cfg, cam.width, cam.height, spp)
        out.append(renderer.render(_c2w(cam.forward, cam.up), seed + i))
    return out


def load_or_render(
    folder: str | Path, res: int, spp: int
) -> tuple[np.ndarray, list[PerspectiveCamera], list[np.ndarray]]:
    """The cached cube ``(6, res, res, 3, 4)``, the seam-view cameras and their renders
    ``(res, res, 3, 4)`` each; rendered into ``folder`` (atomically) on first use."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cube_path = folder / f"cube_{res}_spp{spp}.exr"
    views_path = folder / f"views{len(SEAM_VIEWS)}_{res}_spp{spp}.npz"
    cams = [PerspectiveCamera(c.forward, c.up, c.fov_deg, res, res) for c in SEAM_VIEWS]
    if not cube_path.is_file():
        start = time.perf_counter()
        cube, variant = render_cubemap(res, spp)
        write_envmap(cube_path, cube, "cubemap")
        print(f"rendered {cube_path} with {variant} in {time.perf_counter() - start:.1f} s")
    if not views_path.is_file():
        views = render_views(cams, spp)
        with atomic_path(views_path) as tmp:
            np.savez_compressed(tmp, *views)
    with np.load(views_path) as data:
        views = [data[f"arr_{i}"] for i in range(len(cams))]
    return read_envmap(cube_path, "cubemap"), cams, views
