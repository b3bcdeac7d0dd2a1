"""A :class:`DatasetConfig` → Mitsuba scene dict (and the loaded scene's content box).

Every placement (shapes, environment maps, directional lights, cameras) goes through the
world pose R: ``to_world = R · T(center) · R_obj · S``, so a posed dataset is the same content
in rotated world coordinates. The sensor has id ``"camera"``; :mod:`data_gen.render` moves it
per view with ``mi.traverse`` instead of reloading the scene.

Mitsuba's environment maps are y-up; ``envmap`` emitters get Rx(90°) first so their image's
up is the world's +z, then their own ``euler_xyz_deg``, then the world pose.

Textured reflectances become Mitsuba ``checkerboard`` / ``bitmap`` textures; their ``scale``
is the ``to_uv`` transform and a generated ``noise`` bitmap is handed over as an ``mi.Bitmap``
(:func:`data_gen.textures.noise_texture`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from data_gen.cameras import euler_xyz_matrix, mitsuba_to_world
from data_gen.config import DatasetConfig, Material, SceneObject
from data_gen.config_specs import TEXTURE_TYPES, NoiseSpec
from data_gen.textures import noise_texture

__all__ = ["SENSOR_ID", "scene_dict", "torus_mesh", "content_bbox"]

SENSOR_ID = "camera"
_ENVMAP_Z_UP = euler_xyz_matrix([90.0, 0.0, 0.0])


def _affine(rot: np.ndarray | None = None, trans: Any = None, scale: Any = None) -> np.ndarray:
    m = np.eye(4)
    if scale is not None:
        m = np.diag([*np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,)), 1.0]) @ m
    if rot is not None:
        r = np.eye(4)
        r[:3, :3] = rot
        m = r @ m
    if trans is not None:
        m[:3, 3] += np.asarray(trans, dtype=np.float64)
    return m


def _transform(matrix: np.ndarray) -> Any:
    import mitsuba as mi

    return mi.ScalarTransform4f(np.asarray(matrix, dtype=np.float64).tolist())


def _spectrum(value: float | list[float] | dict) -> Any:
    """A config colour as a Mitsuba spectrum: a number, an ``rgb`` triple, or a piecewise-
    linear ``irregular`` spectrum from ``{wavelengths_nm, values}``."""
    if isinstance(value, dict):
        return {
            "type": "irregular",
            "wavelengths": ", ".join(f"{v:.9g}" for v in value["wavelengths_nm"]),
            "values": ", ".join(f"{v:.9g}" for v in value["values"]),
        }
    if isinstance(value, list):
        return {"type": "rgb", "value": value}
    return float(value)


def _texture(value: dict) -> dict[str, Any]:
    """A config texture (``checkerboard`` or ``bitmap``, as plain data) as a Mitsuba texture
    dict."""
    import mitsuba as mi

    su, sv = np.broadcast_to(np.asarray(value["scale"], dtype=np.float64), (2,))
    out: dict[str, Any] = {
        "type": value["type"],
        "to_uv": mi.ScalarTransform4f.scale([float(su), float(sv), 1.0]),
    }
    if value["type"] == "checkerboard":
        out["color0"] = _spectrum(value["color0"])
        out["color1"] = _spectrum(value["color1"])
        return out
    if "noise" in value:
        out["bitmap"] = mi.Bitmap(np.array(noise_texture(NoiseSpec(**value["noise"]))))
    else:
        out["filename"] = value["filename"]
    for key in ("raw", "filter_type", "wrap_mode"):
        if key in value:
            out[key] = value[key]
    return out


def _reflectance(value: float | list[float] | dict) -> Any:
    """A config colour or texture as Mitsuba data."""
    if isinstance(value, dict) and value.get("type") in TEXTURE_TYPES:
        return _texture(value)
    return _spectrum(value)


def _bsdf(mat: Material) -> dict[str, Any]:
    out: dict[str, Any] = {"type": mat.type}
    for key, value in mat.params.items():
        if key == "theta_deg":
            out["theta"] = float(value)
        elif key in ("material", "distribution", "polarizing", "nonlinear"):
            out[key] = value
        elif key in ("int_ior", "ext_ior"):
            out[key] = value
        elif key == "alpha" or key == "transmittance":
            out[key] = float(value)
        else:
            out[key] = _reflectance(value)
    return out


def torus_mesh(
    name: str, major_radius: float, minor_radius: float, segments: int = 64, rings: int = 32
) -> Any:
    """A watertight torus around the local z axis as an ``mi.Mesh`` (needs a set variant)."""
    import mitsuba as mi

    u = 2 * math.pi * np.arange(segments) / segments
    v = 2 * math.pi * np.arange(rings) / rings
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ring = major_radius + minor_radius * np.cos(vv)
    pos = np.stack((ring * np.cos(uu), ring * np.sin(uu), minor_radius * np.sin(vv)), -1)
    nrm = np.stack((np.cos(vv) * np.cos(uu), np.cos(vv) * np.sin(uu), np.sin(vv)), -1)
    idx = np.arange(segments * rings).reshape(segments, rings)
    a = idx
    b = np.roll(idx, -1, axis=0)
    c = np.roll(np.roll(idx, -1, axis=0), -1, axis=1)
    d = np.roll(idx, -1, axis=1)
    faces = np.concatenate(
        (np.stack((a, b, c), -1).reshape(-1, 3), np.stack((a, c, d), -1).reshape(-1, 3))
    )
    mesh = mi.Mesh(name, len(pos.reshape(-1, 3)), len(faces), has_vertex_normals=True)
    params = mi.traverse(mesh)
    params["vertex_positions"] = pos.reshape(-1).astype(np.float32)
    params["vertex_normals"] = nrm.reshape(-1).astype(np.float32)
    params["faces"] = faces.reshape(-1).astype(np.uint32)
    params.update()
    return mesh


def _shape(obj: SceneObject, pose: np.ndarray, cfg: DatasetConfig) -> Any:
    rot = euler_xyz_matrix(getattr(obj, "euler_xyz_deg", [0.0, 0.0, 0.0]))  # spheres: none
    if obj.shape == "sphere":
        local = _affine(rot, obj.center, obj.radius)
        d: dict[str, Any] = {"type": "sphere"}
    elif obj.shape == "box":
        size = obj.size or [1.0, 1.0, 1.0]
        local = _affine(rot, obj.center, 0.5 * np.asarray(size))
        d = {"type": "cube"}
    elif obj.shape == "rectangle":
        size = obj.size or [1.0, 1.0]
        local = _affine(rot, obj.center, [0.5 * size[0], 0.5 * size[1], 1.0])
        d = {"type": "rectangle"}
    elif obj.shape == "disk":
        local = _affine(rot, obj.center, [obj.radius, obj.radius, 1.0])
        d = {"type": "disk"}
    elif obj.shape == "cylinder":
        # Mitsuba's cylinder: radius 1 around z from z = 0 to 1; centre it on obj.center.
        local = (
            _affine(rot, obj.center)
            @ _affine(scale=[obj.radius, obj.radius, obj.length])
            @ _affine(trans=[0.0, 0.0, -0.5])
        )
        d = {"type": "cylinder"}
    elif obj.shape == "torus":
        local = _affine(rot, obj.center)
        mesh = torus_mesh(obj.name, obj.major_radius, obj.minor_radius)
        d = {"type": "_object", "object": mesh}
    elif obj.shape == "mesh":
        local = _affine(rot, obj.center, obj.scale)
        ext = str(obj.filename).rsplit(".", 1)[-1].lower()
        d = {"type": ext, "filename": obj.filename}
    else:  # validated in config
        raise ValueError(f"{cfg.source}: unknown shape {obj.shape!r}")
    to_world = pose @ local
    if d["type"] == "_object":
        import mitsuba as mi

        mesh = d["object"]
        params = mi.traverse(mesh)
        verts = np.asarray(params["vertex_positions"], dtype=np.float64).reshape(-1, 3)
        nrms = np.asarray(params["vertex_normals"], dtype=np.float64).reshape(-1, 3)
        verts = verts @ to_world[:3, :3].T + to_world[:3, 3]
        nrms = nrms @ to_world[:3, :3].T  # rotation only (no scale for tori)
        params["vertex_positions"] = verts.reshape(-1).astype(np.float32)
        params["vertex_normals"] = nrms.reshape(-1).astype(np.float32)
        params.update()
        if obj.material is not None:
            mesh_bsdf = mi.load_dict(_bsdf(cfg.materials[obj.material]))
            mesh.set_bsdf(mesh_bsdf)
        if obj.emitter is not None:
            raise ValueError(f"{cfg.source}: object {obj.name!r}: a torus cannot be an emitter")
        return mesh
    d["to_world"] = _transform(to_world)
    if obj.flip_normals:
        d["flip_normals"] = True
    if obj.material is not None:
        d["bsdf"] = _bsdf(cfg.materials[obj.material])
    if obj.emitter is not None:
        d["emitter"] = {"type": "area", "radiance": _spectrum(obj.emitter.radiance)}
    return d


def scene_dict(
    cfg: DatasetConfig,
    width: int,
    height: int,
    spp: int,
    world_rotation: np.ndarray,
    first_c2w: np.ndarray,
) -> dict[str, Any]:
    """The Mitsuba scene dict (a variant must be set). ``first_c2w`` is the OpenGL pose the
    sensor starts at."""
    pose = _affine(world_rotation)
    scene: dict[str, Any] = {
        "type": "scene",
        "integrator": {
            "type": "stokes",
            "nested": {"type": "path", "max_depth": int(cfg.render.max_depth)},
        },
        SENSOR_ID: {
            "type": "perspective",
            "id": SENSOR_ID,
            "fov": float(cfg.render.fov_deg),
            "fov_axis": "x",
            "near_clip": 0.01,
            "far_clip": 1.0e4,
            "to_world": _transform(mitsuba_to_world(first_c2w)),
            "film": {
                "type": "hdrfilm",
                "width": int(width),
                "height": int(height),
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
                "component_format": "float32",
            },
            "sampler": {"type": "independent", "sample_count": int(spp)},
        },
    }
    for i, em in enumerate(cfg.emitters):
        key = f"emitter_{i}"
        if em.type == "constant":
            scene[key] = {"type": "constant", "radiance": _spectrum(em.params.get("radiance", 1.0))}
        elif em.type == "envmap":
            if "filename" not in em.params:
                raise ValueError(f"{cfg.source}: emitters[{i}].filename: an envmap needs a file")
            rot = world_rotation @ euler_xyz_matrix(em.params.get("euler_xyz_deg", [0, 0, 0]))
            scene[key] = {
                "type": "envmap",
                "filename": em.params["filename"],
                "scale": float(em.params.get("scale", 1.0)),
                "to_world": _transform(_affine(rot @ _ENVMAP_Z_UP)),
            }
        elif em.type == "directional":
            direction = world_rotation @ np.asarray(em.params.get("direction", [0, 0, -1.0]))
            scene[key] = {
                "type": "directional",
                "direction": direction.tolist(),
                "irradiance": _spectrum(em.params.get("irradiance", 1.0)),
            }
    for obj in cfg.objects:
        shape = _shape(obj, pose, cfg)
        if isinstance(shape, dict):
            shape["id"] = obj.name
        scene[obj.name] = shape
    return scene


def content_bbox(scene: Any, cfg: DatasetConfig, world_rotation: np.ndarray) -> np.ndarray:
    """(2, 3) world box of the content: the config's ``scene_bbox`` (rotated by the world
    pose: the box of its rotated corners), else the union of the non-background shapes'
    boxes, padded by 2 % of the largest extent (so flat floors get a thickness)."""
    if cfg.scene_bbox is not None:
        lo, hi = np.asarray(cfg.scene_bbox, dtype=np.float64)
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        pts = corners @ np.asarray(world_rotation).T
        return np.stack((pts.min(0), pts.max(0)))
    keep = {o.name for o in cfg.objects if not o.background}
    boxes = []
    for shape in scene.shapes():
        if shape.id() in keep:
            bb = shape.bbox()
            boxes.append((np.array(bb.min, dtype=np.float64), np.array(bb.max, dtype=np.float64)))
    if not boxes:
        raise ValueError(f"{cfg.source}: every object is 'background'; set scene_bbox")
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    pad = 0.02 * float((hi - lo).max())
    return np.stack((lo - pad, hi + pad))
