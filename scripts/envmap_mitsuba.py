"""Mitsuba-rendered polarized environment maps (source (b) of the env-map issue).

Renders, from one point inside a scene, the six 90° faces of a cubemap in the PSH face
conventions (``nesp_s2l2.envmap.grid("cubemap", n)``: forward/up per face) and any extra
perspective views, with Mitsuba's ``stokes`` integrator through ``data_gen`` (all Mitsuba
imports stay there). The Stokes parameters come out in each camera's Mitsuba frame, which
is exactly the cubemap frame field. Mitsuba 3 has no spherical (equirect) sensor, so equirect
maps of the scene are made by resampling the cube.

The scene is data_gen's "gallery" preset (plastic, gold, glass, rough metals under an area
light) inside the polarizing dome of its "tiny" preset, so that the background is strongly
linearly polarized in every direction — what makes frame-field artifacts visible.

    python scripts/envmap_mitsuba.py --res 64 --spp 128 --out results/envmap/mitsuba

writes ``cube_<res>.exr`` (3×4 cross, S0.R … S3.B) and ``views_<res>.npz`` (seam-crossing
perspective views with their cameras) and is reused by the figure scripts.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from tqdm.auto import tqdm

from nesp_s2l2.envmap import PerspectiveCamera, read_envmap, write_envmap
from nesp_s2l2.envmap.grids import CUBE_FORWARD, CUBE_UP

REPO = Path(__file__).resolve().parents[1]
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
    gallery = yaml.safe_load((REPO / "configs/data/gallery.yaml").read_text())
    tiny = yaml.safe_load((REPO / "configs/data/tiny.yaml").read_text())
    cfg = copy.deepcopy(gallery)
    cfg["name"] = "envmap_gallery"
    cfg["render"].update(width=res, height=res, spp=spp, fov_deg=fov_deg)
    cfg["materials"]["sky_polarizer"] = tiny["materials"]["sky_polarizer"]
    cfg["objects"].append(next(o for o in tiny["objects"] if o["name"] == "dome"))
    return cfg


def _renderer(cfg_dict: dict, width: int, height: int, spp: int):
    from data_gen.config import parse_config
    from data_gen.render import ViewRenderer
    from data_gen.variant import choose_variant

    cfg = parse_config(cfg_dict, source="envmap_mitsuba")
    variant, _ = choose_variant("auto")
    c2w = np.eye(4)
    return ViewRenderer(cfg, width, height, spp, variant, np.eye(3), c2w), variant


def _c2w(forward, up, centre=CENTRE) -> np.ndarray:
    from data_gen.cameras import look_at

    eye = np.asarray(centre, dtype=np.float64)
    return look_at(eye, eye + np.asarray(forward, dtype=np.float64), np.asarray(up))


def render_cubemap(res: int, spp: int, seed: int = 0) -> tuple[np.ndarray, str]:
    """``(6, res, res, 3, 4)`` float32 cubemap of the scene, and the Mitsuba variant used."""
    renderer, variant = _renderer(scene_config(res, spp), res, res, spp)
    faces = []
    for f in tqdm(range(6), desc="cube faces", leave=False):
        faces.append(renderer.render(_c2w(CUBE_FORWARD[f].tolist(), CUBE_UP[f].tolist()), seed + f))
    return np.stack(faces), variant


def render_views(cameras, spp: int, seed: int = 100) -> list[np.ndarray]:
    """Mitsuba renders of perspective cameras at the centre: ``(H, W, 3, 4)`` each."""
    out = []
    for i, cam in enumerate(tqdm(cameras, desc="views", leave=False)):
        renderer, _ = _renderer(
            scene_config(cam.width, spp, cam.fov_deg), cam.width, cam.height, spp
        )
        out.append(renderer.render(_c2w(cam.forward, cam.up), seed + i))
    return out


def load_or_render(folder: Path, res: int, spp: int) -> tuple[np.ndarray, list, list]:
    """Cached cube and seam views (rendered on first use)."""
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
        tmp = views_path.with_name(views_path.stem + ".tmp.npz")
        np.savez_compressed(tmp, *views)
        tmp.replace(views_path)
    with np.load(views_path) as data:
        views = [data[f"arr_{i}"] for i in range(len(cams))]
    return read_envmap(cube_path, "cubemap"), cams, views


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--res", type=int, default=64, help="cube face size")
    parser.add_argument("--spp", type=int, default=128)
    parser.add_argument("--out", default=str(REPO / "results/envmap/mitsuba"))
    args = parser.parse_args(argv)
    cube, cams, views = load_or_render(Path(args.out), args.res, args.spp)
    print(f"cube {cube.shape}, {len(views)} seam views in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
