"""Mitsuba side of the tabulated-pBRDF rendering study (nesp_s2l2.experiments.mueller_render).

- :func:`mitsuba_env_bitmap`: an environment function written as a Mitsuba ``envmap`` bitmap.
  Mitsuba's envmap (``src/emitters/envmap.cpp``, 3.9) looks up local direction v through
  u = atan2(v.x, −v.z)/2π, θ = acos(v.y), then bilinearly with COLUMN j centred at
  u = (j + ½)/W (``half_texel``, periodic) and ROW i at θ = iπ/(H − 1) (rows on the poles,
  not pixel centres). With ``to_world`` = Rx(90°) (the project's z-up convention,
  ``data_gen/scene.py``) the texel (i, j) looks along world
  (sin φ sin θ, cos φ sin θ, cos θ), φ = 2π(j + ½)/W. The bitmap holds the environment's s0
  evaluated exactly there, so Mitsuba's radiance is the bilinear interpolant of the same
  analytic function the quadrature evaluates at its own nodes.
- :func:`scene_dict` / :func:`render_mitsuba`: the sphere with ``pplastic`` under that
  envmap, Mitsuba's ``stokes`` integrator around ``path`` (max_depth 2: direct light only,
  ``hide_emitters``: background 0), box pixel filter; Stokes images in the Mitsuba camera
  frame (the project's datasets' frame), channel mean of R, G, B (grey scene).
- :func:`isotropic_mueller`: :func:`data_gen.mueller.bsdf_mueller` evaluated once per
  distinct pair up to a rotation about the normal (exact for isotropic BSDFs), which makes
  tabulating on θφ grids cheap; :func:`exact_mueller`: the plain per-pair evaluator.
- :func:`run`: the whole study (what ``scripts/mueller_render.py`` calls).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from data_gen.mueller import bsdf_mueller, load_bsdf, mueller_function, reexpress_mueller
from data_gen.variant import SCALAR_VARIANT, set_variant
from nesp_s2l2.experiments import mueller_render as mr
from nesp_s2l2.io.atomic import atomic_path, write_json_atomic, write_text_atomic
from nesp_s2l2.rotations import rot_x

__all__ = [
    "BSDF",
    "mitsuba_texel_directions",
    "mitsuba_env_bitmap",
    "scene_dict",
    "render_mitsuba",
    "load_or_render",
    "exact_mueller",
    "isotropic_mueller",
    "run",
]

#: The sphere's material: Mitsuba's polarized plastic, grey, GGX α = 0.25.
BSDF: dict[str, Any] = {
    "type": "pplastic",
    "diffuse_reflectance": 0.5,
    "distribution": "ggx",
    "alpha": 0.25,
}


def mitsuba_texel_directions(res: int) -> np.ndarray:
    """World viewing directions ``(res, 2·res, 3)`` of Mitsuba's envmap texels (module
    docstring) for ``to_world`` = Rx(90°)."""
    if res < 3:
        raise ValueError(f"res: Mitsuba needs an envmap at least 3 texels high, got {res}")
    theta = np.arange(res) * math.pi / (res - 1)
    phi = (np.arange(2 * res) + 0.5) * 2 * math.pi / (2 * res)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    return np.stack(
        (np.sin(phi)[None] * st, np.cos(phi)[None] * st, np.broadcast_to(ct, (res, 2 * res))), -1
    )


def mitsuba_env_bitmap(
    env: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], res: int
) -> np.ndarray:
    """``(res, 2·res, 3)`` float32 grey bitmap of ``env``'s s0 at Mitsuba's texel directions."""
    from nesp_s2l2.envmap.grids import frame_field

    d = torch.from_numpy(mitsuba_texel_directions(res).reshape(-1, 3))
    s0 = env(d, frame_field("duff", -d))[:, 0].numpy().reshape(res, 2 * res)
    if float(s0.min()) < 0:
        raise ValueError("env: negative radiance cannot be written to a Mitsuba envmap")
    return np.repeat(s0[..., None], 3, axis=-1).astype(np.float32)


def scene_dict(
    view: mr.SphereView,
    bitmap: np.ndarray,
    spp: int,
    bsdf: dict[str, Any] | None = None,
    show_sphere: bool = True,
) -> dict[str, Any]:
    """Mitsuba scene dict: ``view``'s camera and sphere (``bsdf``, default :data:`BSDF`), the
    envmap ``bitmap`` with Rx(90°), ``stokes``/``path`` max_depth 2. ``show_sphere=False``
    drops the sphere and shows the envmap directly (the orientation check)."""
    set_variant(SCALAR_VARIANT)
    import mitsuba as mi

    sensor = {
        "type": "perspective",
        "fov": float(view.fov_deg),
        "fov_axis": "x",
        "to_world": mi.ScalarTransform4f().look_at(
            origin=list(view.eye), target=list(view.target), up=list(view.up)
        ),
        "film": {
            "type": "hdrfilm",
            "width": view.width,
            "height": view.height,
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
        },
        "sampler": {"type": "independent", "sample_count": int(spp)},
    }
    scene: dict[str, Any] = {
        "type": "scene",
        "integrator": {
            "type": "stokes",
            "integrator": {"type": "path", "max_depth": 2, "hide_emitters": show_sphere},
        },
        "sensor": sensor,
        "env": {
            "type": "envmap",
            "bitmap": mi.Bitmap(np.ascontiguousarray(bitmap, dtype=np.float32)),
            "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], 90),
        },
    }
    if show_sphere:
        scene["sphere"] = {
            "type": "sphere",
            "center": list(view.center),
            "radius": float(view.radius),
            "bsdf": dict(bsdf or BSDF),
        }
    return scene


def render_mitsuba(scene: dict[str, Any], seed: int) -> np.ndarray:
    """``(H, W, 4)`` float64 Stokes image (Mitsuba camera frame), mean over R, G, B."""
    set_variant(SCALAR_VARIANT)
    import mitsuba as mi

    loaded = mi.load_dict(scene)
    names = ["R", "G", "B", *loaded.integrator().aov_names()]
    image = np.array(mi.render(loaded, seed=int(seed)), dtype=np.float64)
    index = {n: i for i, n in enumerate(names)}
    return np.stack(
        [np.mean([image[..., index[f"S{k}.{c}"]] for c in "RGB"], axis=0) for k in range(4)], -1
    )


def load_or_render(
    folder: Path, view: mr.SphereView, bitmap: np.ndarray, spp: int, seeds: tuple[int, ...]
) -> tuple[list[np.ndarray], float]:
    """Mitsuba renders for ``seeds``, cached in ``folder`` by a hash of everything that
    determines them; returns (images, seconds spent rendering now)."""
    key = hashlib.sha1(json.dumps([repr(view), BSDF, spp]).encode() + bitmap.tobytes()).hexdigest()[
        :12
    ]
    images, spent = [], 0.0
    for seed in seeds:
        path = folder / f"mitsuba_{key}_spp{spp}_seed{seed}.npy"
        if not path.is_file():
            start = time.perf_counter()
            img = render_mitsuba(scene_dict(view, bitmap, spp), seed)
            spent += time.perf_counter() - start
            with atomic_path(path) as tmp:
                np.save(tmp, img)
        images.append(np.load(path))
    return images, spent


def exact_mueller(bsdf: dict[str, Any] | None = None) -> mr.MuellerFn:
    """Per-pair :func:`data_gen.mueller.mueller_function` of ``bsdf`` as a torch MuellerFn."""
    fn = mueller_function(dict(bsdf or BSDF))
    return lambda wi, wo, frame_in, frame_out: torch.from_numpy(fn(wi, wo, frame_in, frame_out))


def isotropic_mueller(bsdf: dict[str, Any] | None = None, decimals: int = 9) -> mr.MuellerFn:
    """Like :func:`exact_mueller`, evaluating Mitsuba once per pair up to a rotation about the
    normal: each pair is turned by −φ_i (frames with it), distinct canonical pairs (rounded to
    ``decimals``) are evaluated in Mitsuba's own bases, and the matrices re-expressed in the
    turned frames. Exact for isotropic BSDFs (pplastic with one α); on θφ grids with equal φ
    steps it needs n_θ,in · n_θ,out · n_φ evaluations instead of all pairs."""
    loaded = load_bsdf(dict(bsdf or BSDF))

    def fn(wi, wo, frame_in, frame_out):  # type: ignore[no-untyped-def]
        wi, wo = np.asarray(wi, dtype=np.float64), np.asarray(wo, dtype=np.float64)
        phi = np.arctan2(wi[:, 1], wi[:, 0])
        c, s = np.cos(-phi), np.sin(-phi)
        rot = np.zeros((len(wi), 3, 3))
        rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1] = c, -s, s, c
        rot[:, 2, 2] = 1.0
        wi_c, wo_c = (rot @ wi[..., None])[..., 0], (rot @ wo[..., None])[..., 0]
        wi_c[:, 1] = 0.0  # exactly in the xz-plane
        wi_c /= np.linalg.norm(wi_c, axis=1, keepdims=True)
        wo_c /= np.linalg.norm(wo_c, axis=1, keepdims=True)
        keys = np.round(np.concatenate((wi_c, wo_c), axis=1), decimals)
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        ui, uo = uniq[:, :3], uniq[:, 3:]
        ui /= np.linalg.norm(ui, axis=1, keepdims=True)
        uo /= np.linalg.norm(uo, axis=1, keepdims=True)
        m_u, f_in_u, f_out_u = bsdf_mueller(loaded, ui, uo)
        inverse = inverse.reshape(-1)
        f_in_c = rot @ np.asarray(frame_in, dtype=np.float64)
        f_out_c = rot @ np.asarray(frame_out, dtype=np.float64)
        # The canonical node's Mitsuba frames have (up to rounding) the turned pair's z.
        f_in_m = _with_z(f_in_u[inverse], f_in_c[:, :, 2])
        f_out_m = _with_z(f_out_u[inverse], f_out_c[:, :, 2])
        m = reexpress_mueller(m_u[inverse], f_in_m, f_in_c, f_out_m, f_out_c)
        return torch.from_numpy(m)

    return fn


def _with_z(frames: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Frames re-orthonormalized to the given z (x projected, y = z × x): ``(N, 3, 3)``."""
    x = frames[:, :, 0] - (frames[:, :, 0] * z).sum(-1, keepdims=True) * z
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return np.stack((x, np.cross(z, x), z), axis=-1)


def run(
    out: str | Path,
    cache: str | Path | None = None,
    width: int = 40,
    env_res: int = 32,
    mitsuba_env_res: int = 256,
    spp: int = 1024,
    table_theta: int = 13,
    table_phi: int = 48,
    tilt_deg: float = 45.0,
    figure: str | Path | None = None,
) -> dict[str, Any]:
    """The study: Mitsuba reference (two seeds, unpolarized sky), exact per-pair quadrature,
    frame-free table, θφ and Duff frame-based tables, for the unpolarized and the polarized
    Rayleigh sky. Writes ``results.json``, ``results.md`` (and the figure) under ``out``."""
    from nesp_s2l2.mueller_table import DirectionGrid, MuellerTable

    out = Path(out)
    cache = Path(cache) if cache is not None else out / "cache"
    cfg = mr.StudyConfig(view=mr.SphereView(width=width, height=width, supersample=1))
    cfg.env_res = env_res
    view = cfg.view
    timings: dict[str, float] = {}
    env_pol = mr.rayleigh_env(cfg.sun, cfg.dop_max, polarized=True)
    env_unpol = mr.rayleigh_env(cfg.sun, cfg.dop_max, polarized=False)
    bitmap = mitsuba_env_bitmap(env_unpol, mitsuba_env_res)
    (mitsuba_a, mitsuba_b), timings["mitsuba_render_s"] = load_or_render(
        cache, view, bitmap, spp, (1, 2)
    )

    quad = mr.EnvQuadrature.equirect(env_res, [env_unpol, env_pol])
    grid = DirectionGrid.hemisphere(table_theta, table_phi)
    iso = isotropic_mueller()
    tilt = rot_x(math.radians(tilt_deg)).numpy()
    tables = {}
    for name, field, rot in (
        ("theta_phi", "theta_phi", None),
        ("duff", "duff", None),
        ("theta_phi_tilted", "theta_phi", tilt),
        ("duff_tilted", "duff", tilt),
    ):
        tables[name], timings[f"build_{name}_s"] = mr.timed(
            lambda f=field, r=rot: MuellerTable.from_function(
                iso, grid, grid, f, to_world=r, chunk=grid.size**2
            )
        )

    def table(name: str, method: str, renormalize: bool = False) -> Callable[[], torch.Tensor]:
        return lambda: mr.render_sphere_table(view, quad, tables[name], method, renormalize)

    images: dict[str, np.ndarray] = {}
    renders: dict[str, Callable[[], torch.Tensor]] = {
        "exact": lambda: mr.render_sphere(view, quad, mr.exact_transport(exact_mueller())),
        "frame_free": table("theta_phi", "frame_free"),
        "frame_free_renorm": table("theta_phi", "frame_free", True),
        "frame_free_tilted_storage": table("theta_phi_tilted", "frame_free"),
        "table_theta_phi": table("theta_phi", "frame"),
        "table_duff": table("duff", "frame"),
        "table_theta_phi_tilted": table("theta_phi_tilted", "frame"),
        "table_duff_tilted": table("duff_tilted", "frame"),
    }
    for name, fn in renders.items():
        img, timings[f"{name}_s"] = mr.timed(fn)
        images[name] = img.numpy()
        print(f"{name}: {timings[f'{name}_s']:.1f} s", flush=True)

    mask = view.interior_mask().numpy()
    unpol = {"mitsuba": mitsuba_a, "mitsuba_seed2": mitsuba_b}
    unpol.update({k: v[0] for k, v in images.items()})
    pol = {k: v[1] for k, v in images.items()}
    results = {
        "config": {
            **cfg.to_dict(),
            "bsdf": BSDF,
            "spp": spp,
            "mitsuba_env_res": mitsuba_env_res,
            "table": {
                "n_theta": table_theta,
                "n_phi": table_phi,
                "pairs": grid.size**2,
                "tilted_storage_deg": tilt_deg,
            },
            "pixels_scored": int(mask.sum()),
        },
        "unpolarized": mr.compare(unpol, "mitsuba", mask),
        "unpolarized_vs_exact": mr.compare(unpol, "exact", mask),
        "polarized": mr.compare(pol, "exact", mask),
        "timings_s": timings,
    }
    results["targets"] = mr.targets(
        results["unpolarized"], results["unpolarized_vs_exact"], results["polarized"]
    )
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "results.json", results)
    md = (
        mr.markdown_table(
            "Unpolarized Rayleigh s0 sky vs Mitsuba (seed 1)",
            results["unpolarized"],
            "mitsuba_seed2 = Mitsuba's noise floor.",
        )
        + "\n"
        + mr.markdown_table("Unpolarized sky vs exact quadrature", results["unpolarized_vs_exact"])
        + "\n"
        + mr.markdown_table("Polarized Rayleigh sky vs exact quadrature", results["polarized"])
        + "\n### Targets (mr.targets)\n\n| method | "
        + " | ".join(next(iter(results["targets"].values())))
        + " |\n|"
        + "---|" * 5
        + "\n"
        + "".join(
            f"| {k} | " + " | ".join("yes" if x else "NO" for x in v.values()) + " |\n"
            for k, v in results["targets"].items()
        )
    )
    write_text_atomic(out / "results.md", md)
    mr.save_arrays(
        out / "images.npz",
        {
            **{f"unpol_{k}": v for k, v in unpol.items()},
            **{f"pol_{k}": v for k, v in pol.items()},
            "mask": mask,
        },
    )
    if figure is not None:
        mr.figure(figure, unpol, pol, mask)
    return results
