"""Dataset configs: YAML → typed dataclasses, with errors that name the key and the file.

A config (``configs/data/<name>.yaml``) has these top-level sections (all but ``objects``
optional; see ``docs/datagen.md`` and the shipped presets for examples):

``name``, ``description``
``render``     width, height, spp, max_depth, seed, variant, fov_deg
``cameras``    target, up, radius, groups: [{split, placement, count, elevation_deg, ...}]
``world_pose`` euler_xyz_deg (rotation of scene AND cameras together; paper Fig. 13)
``materials``  name → {type: pplastic | plastic | conductor | roughconductor | dielectric |
               roughdielectric | diffuse | polarizer, <type's parameters>}
``emitters``   [{type: constant | envmap | directional, ...}]  (area lights: ``emitter`` on
               an object)
``objects``    [{shape: sphere | box | rectangle | disk | cylinder | torus | mesh, material,
               geometry keys, emitter, background}]
``scene_bbox`` [[xmin, ymin, zmin], [xmax, ymax, zmax]] (default: union of the non-background
               objects' boxes)

This module has no Mitsuba import; :mod:`data_gen.scene` turns a config into a scene dict.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

__all__ = [
    "ConfigError",
    "RenderSettings",
    "CameraGroup",
    "CameraSettings",
    "WorldPose",
    "Material",
    "AreaEmitter",
    "SceneObject",
    "Emitter",
    "DatasetConfig",
    "load_config",
    "parse_config",
    "MATERIAL_PARAMS",
    "EMITTER_PARAMS",
    "SHAPES",
    "PLACEMENTS",
]


class ConfigError(ValueError):
    """A config problem; the message names the file and the key."""


PLACEMENTS = ("orbit", "upper_hemisphere", "full_sphere")
SPLIT_NAMES = ("train", "val", "test")

# Parameter kinds: "color" (number or [r, g, b]), "float", "ior" (number or a Mitsuba IOR
# name such as "bk7"), "str", "bool".
MATERIAL_PARAMS: dict[str, dict[str, str]] = {
    "diffuse": {"reflectance": "color"},
    "plastic": {
        "diffuse_reflectance": "color",
        "specular_reflectance": "color",
        "int_ior": "ior",
        "ext_ior": "ior",
        "nonlinear": "bool",
    },
    "pplastic": {
        "diffuse_reflectance": "color",
        "specular_reflectance": "color",
        "alpha": "float",
        "int_ior": "ior",
        "ext_ior": "ior",
    },
    "conductor": {"material": "str", "eta": "color", "k": "color", "specular_reflectance": "color"},
    "roughconductor": {
        "material": "str",
        "eta": "color",
        "k": "color",
        "specular_reflectance": "color",
        "alpha": "float",
        "distribution": "str",
    },
    "dielectric": {
        "int_ior": "ior",
        "ext_ior": "ior",
        "specular_reflectance": "color",
        "specular_transmittance": "color",
    },
    "roughdielectric": {
        "int_ior": "ior",
        "ext_ior": "ior",
        "specular_reflectance": "color",
        "specular_transmittance": "color",
        "alpha": "float",
        "distribution": "str",
    },
    # Ideal linear polarizer sheet; transmission axis at theta_deg from the surface's first
    # tangent (on a sphere: the horizontal e_phi direction).
    "polarizer": {"theta_deg": "float", "transmittance": "float", "polarizing": "bool"},
}

EMITTER_PARAMS: dict[str, dict[str, str]] = {
    "constant": {"radiance": "color"},
    "envmap": {"filename": "path", "scale": "float", "euler_xyz_deg": "vec3"},
    "directional": {"direction": "vec3", "irradiance": "color"},
}

# Geometry keys each shape accepts (besides shape, name, material, emitter, background).
SHAPES: dict[str, tuple[str, ...]] = {
    "sphere": ("center", "radius"),
    "box": ("center", "size", "euler_xyz_deg"),
    "rectangle": ("center", "size", "euler_xyz_deg"),
    "disk": ("center", "radius", "euler_xyz_deg"),
    "cylinder": ("center", "radius", "length", "euler_xyz_deg"),
    "torus": ("center", "major_radius", "minor_radius", "euler_xyz_deg"),
    "mesh": ("filename", "center", "scale", "euler_xyz_deg"),
}
_OBJECT_COMMON = ("name", "shape", "material", "emitter", "background", "flip_normals")


@dataclass
class RenderSettings:
    """How each view is rendered.

    Attributes:
        width, height: image size (height defaults to width).
        spp: samples per pixel.
        max_depth: path length limit of the ``path`` integrator (−1 = unlimited).
        seed: base seed; view i uses seed · 100003 + i.
        variant: ``"auto"`` (LLVM when a working libLLVM >= 17 is found, else scalar) or a
            Mitsuba variant name (``*_polarized``).
        fov_deg: horizontal field of view.
    """

    width: int = 64
    height: int | None = None
    spp: int = 64
    max_depth: int = 8
    seed: int = 0
    variant: str = "auto"
    fov_deg: float = 40.0


@dataclass
class CameraGroup:
    """A set of cameras of one split, all looking at ``CameraSettings.target``.

    Attributes:
        split: ``train``, ``val`` or ``test``.
        placement: ``orbit`` (ring at ``elevation_deg``, azimuths evenly spaced from
            ``azimuth_offset_deg``, or the explicit ``azimuths_deg``), ``upper_hemisphere``
            (Fibonacci points with elevation in [min_elevation_deg, max_elevation_deg]),
            ``full_sphere`` (Fibonacci points on the whole sphere, poles excluded).
        count: number of cameras (ignored when ``azimuths_deg`` is given).
        radius: distance to the target (default ``CameraSettings.radius``).
        roll_deg: rotation of each camera about its own viewing axis (right-handed about
            the camera's back axis: positive turns its right vector towards its up vector,
            so the content turns clockwise in the image); the paper's Fig. 14.
        spp: samples per pixel of these views (default ``render.spp``): e.g. test views at
            more spp than the training views, so their Monte-Carlo noise caps the measured
            PSNR less.
    """

    split: str = "train"
    placement: str = "orbit"
    count: int = 8
    elevation_deg: float = 0.0
    azimuth_offset_deg: float = 0.0
    azimuths_deg: list[float] | None = None
    min_elevation_deg: float = 5.0
    max_elevation_deg: float = 80.0
    radius: float | None = None
    roll_deg: float = 0.0
    spp: int | None = None


@dataclass
class CameraSettings:
    target: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    up: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    radius: float = 4.0
    groups: list[CameraGroup] = field(default_factory=list)


@dataclass
class WorldPose:
    """Rotation R applied to the scene and the cameras together (x, then y, then z, about the
    fixed world axes: R = Rz · Ry · Rx)."""

    euler_xyz_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class Material:
    name: str
    type: str
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class AreaEmitter:
    radiance: Any = 1.0


@dataclass
class SceneObject:
    """One shape. Geometry keys by shape: see ``SHAPES``; unspecified ones use defaults
    (centre 0, radius 1, size 1, no rotation). ``background`` objects (e.g. a polarizer dome,
    a light) are left out of the automatic scene_bbox."""

    shape: str
    name: str = ""
    material: str | None = None
    emitter: AreaEmitter | None = None
    background: bool = False
    flip_normals: bool = False
    center: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    radius: float = 1.0
    size: list[float] | None = None
    length: float = 1.0
    major_radius: float = 1.0
    minor_radius: float = 0.25
    euler_xyz_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    filename: str | None = None
    scale: float = 1.0


@dataclass
class Emitter:
    type: str
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class DatasetConfig:
    name: str
    description: str = ""
    render: RenderSettings = field(default_factory=RenderSettings)
    cameras: CameraSettings = field(default_factory=CameraSettings)
    world_pose: WorldPose = field(default_factory=WorldPose)
    materials: dict[str, Material] = field(default_factory=dict)
    emitters: list[Emitter] = field(default_factory=list)
    objects: list[SceneObject] = field(default_factory=list)
    scene_bbox: list[list[float]] | None = None
    source: str = "<dict>"

    def to_dict(self) -> dict[str, Any]:
        """The resolved config as plain data (written next to the dataset)."""
        return _plain(self)


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


class _Ctx:
    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, where: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.source}: {where}: {msg}")


def _number(ctx: _Ctx, where: str, value: Any, integer: bool = False) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ctx.error(where, f"expected a number, got {value!r}")
    if integer:
        if float(value) != int(value):
            raise ctx.error(where, f"expected an integer, got {value!r}")
        return int(value)
    if not math.isfinite(float(value)):
        raise ctx.error(where, f"expected a finite number, got {value!r}")
    return float(value)


def _vector(ctx: _Ctx, where: str, value: Any, n: int) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ctx.error(where, f"expected a list of {n} numbers, got {value!r}")
    return [float(_number(ctx, f"{where}[{i}]", v)) for i, v in enumerate(value)]


def _color(ctx: _Ctx, where: str, value: Any) -> float | list[float]:
    if isinstance(value, (list, tuple)):
        rgb = _vector(ctx, where, value, 3)
        if min(rgb) < 0:
            raise ctx.error(where, f"colour values must be >= 0, got {rgb}")
        return rgb
    v = float(_number(ctx, where, value))
    if v < 0:
        raise ctx.error(where, f"must be >= 0, got {v}")
    return v


def _convert(ctx: _Ctx, where: str, tp: Any, value: Any) -> Any:
    """Convert ``value`` to the annotated dataclass field type ``tp``."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(ctx, where, args[0], value)
    if tp is Any:
        return value
    if dataclasses.is_dataclass(tp):
        return _build(ctx, where, tp, value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ctx.error(where, f"expected true or false, got {value!r}")
        return value
    if tp is int:
        return _number(ctx, where, value, integer=True)
    if tp is float:
        return _number(ctx, where, value)
    if tp is str:
        if not isinstance(value, str):
            raise ctx.error(where, f"expected a string, got {value!r}")
        return value
    if origin is list:
        (item,) = typing.get_args(tp)
        if not isinstance(value, list):
            raise ctx.error(where, f"expected a list, got {value!r}")
        return [_convert(ctx, f"{where}[{i}]", item, v) for i, v in enumerate(value)]
    raise ctx.error(where, f"unsupported field type {tp}")  # pragma: no cover


def _build(ctx: _Ctx, where: str, cls: type, data: Any, skip: tuple[str, ...] = ()) -> Any:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ctx.error(where, f"expected a mapping, got {type(data).__name__} {data!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.name not in skip]
    for key in data:
        if key not in names:
            raise ctx.error(f"{where}.{key}" if where else key, f"unknown key (allowed: {names})")
    kwargs = {
        key: _convert(ctx, f"{where}.{key}" if where else key, hints[key], value)
        for key, value in data.items()
    }
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ctx.error(where or "<top>", str(exc)) from exc


def _typed_plugin(ctx, where: str, kind: str, table: dict, spec: Any, base: Path):
    """A ``{type: ..., params...}`` mapping checked against ``table`` (type → parameter
    schema): returns (type, typed params); errors name ``where`` and the known types."""
    if not isinstance(spec, dict) or "type" not in spec:
        raise ctx.error(where, "expected a mapping with a 'type'")
    spec = dict(spec)
    ptype = spec.pop("type")
    if ptype not in table:
        raise ctx.error(f"{where}.type", f"unknown {kind} {ptype!r} (known: {sorted(table)})")
    return ptype, _typed_params(ctx, where, table[ptype], spec, base)


def _typed_params(
    ctx: _Ctx, where: str, schema: dict[str, str], data: dict[str, Any], base: Path
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key not in schema:
            raise ctx.error(f"{where}.{key}", f"unknown key (allowed: {sorted(schema)})")
        kind = schema[key]
        w = f"{where}.{key}"
        if kind == "color":
            out[key] = _color(ctx, w, value)
        elif kind == "float":
            out[key] = float(_number(ctx, w, value))
        elif kind == "vec3":
            out[key] = _vector(ctx, w, value, 3)
        elif kind == "ior":
            out[key] = value if isinstance(value, str) else float(_number(ctx, w, value))
        elif kind == "bool":
            out[key] = _convert(ctx, w, bool, value)
        elif kind == "path":
            path = (base / _convert(ctx, w, str, value)).resolve()
            if not path.is_file():
                raise ctx.error(w, f"file not found: {path}")
            out[key] = str(path)
        else:
            out[key] = _convert(ctx, w, str, value)
    return out


def _check_positive(ctx: _Ctx, where: str, value: float, strict: bool = True) -> None:
    if value <= 0 if strict else value < 0:
        raise ctx.error(where, f"must be {'>' if strict else '>='} 0, got {value}")


def parse_config(data: Any, source: str = "<dict>", base_dir: Path | None = None) -> DatasetConfig:
    """Validate a config mapping (as read from YAML) into a :class:`DatasetConfig`."""
    ctx = _Ctx(source)
    base = base_dir or Path.cwd()
    if not isinstance(data, dict):
        raise ctx.error("<top>", f"expected a mapping of sections, got {type(data).__name__}")
    top = [f.name for f in dataclasses.fields(DatasetConfig) if f.name != "source"]
    for key in data:
        if key not in top:
            raise ctx.error(key, f"unknown key (allowed: {top})")
    if "name" not in data:
        raise ctx.error("name", "missing (the dataset's name)")
    name = _convert(ctx, "name", str, data["name"])
    render = _build(ctx, "render", RenderSettings, data.get("render"))
    cameras_raw = dict(data.get("cameras") or {})
    groups_raw = cameras_raw.pop("groups", None)
    cameras = _build(ctx, "cameras", CameraSettings, cameras_raw, skip=("groups",))
    if not isinstance(groups_raw, list) or not groups_raw:
        raise ctx.error("cameras.groups", "need a non-empty list of camera groups")
    cameras.groups = [
        _build(ctx, f"cameras.groups[{i}]", CameraGroup, g) for i, g in enumerate(groups_raw)
    ]
    world_pose = _build(ctx, "world_pose", WorldPose, data.get("world_pose"))

    materials: dict[str, Material] = {}
    mats_raw = data.get("materials") or {}
    if not isinstance(mats_raw, dict):
        raise ctx.error("materials", "expected a mapping name -> {type: ..., ...}")
    for mname, spec in mats_raw.items():
        mtype, params = _typed_plugin(
            ctx, f"materials.{mname}", "material", MATERIAL_PARAMS, spec, base
        )
        materials[str(mname)] = Material(str(mname), mtype, params)

    emitters: list[Emitter] = []
    for i, spec in enumerate(data.get("emitters") or []):
        etype, params = _typed_plugin(ctx, f"emitters[{i}]", "emitter", EMITTER_PARAMS, spec, base)
        emitters.append(Emitter(etype, params))

    objects: list[SceneObject] = []
    objs_raw = data.get("objects")
    if not isinstance(objs_raw, list) or not objs_raw:
        raise ctx.error("objects", "need a non-empty list of objects")
    for i, spec in enumerate(objs_raw):
        w = f"objects[{i}]"
        if not isinstance(spec, dict) or "shape" not in spec:
            raise ctx.error(w, "expected a mapping with a 'shape'")
        shape = spec["shape"]
        if shape not in SHAPES:
            raise ctx.error(f"{w}.shape", f"unknown shape {shape!r} (known: {sorted(SHAPES)})")
        allowed = set(SHAPES[shape]) | set(_OBJECT_COMMON)
        for key in spec:
            if key not in allowed:
                raise ctx.error(
                    f"{w}.{key}", f"unknown key for shape {shape!r} (allowed: {sorted(allowed)})"
                )
        obj = _build(ctx, w, SceneObject, spec)
        obj.name = obj.name or f"{shape}_{i}"
        for key in ("center",):
            obj.center = _vector(ctx, f"{w}.{key}", obj.center, 3)
        obj.euler_xyz_deg = _vector(ctx, f"{w}.euler_xyz_deg", obj.euler_xyz_deg, 3)
        if obj.size is not None:
            obj.size = _vector(ctx, f"{w}.size", obj.size, 3 if shape == "box" else 2)
        for key in ("radius", "length", "major_radius", "minor_radius", "scale"):
            _check_positive(ctx, f"{w}.{key}", getattr(obj, key))
        if obj.material is not None and obj.material not in materials:
            raise ctx.error(
                f"{w}.material", f"unknown material {obj.material!r} (defined: {sorted(materials)})"
            )
        if obj.emitter is not None:
            obj.emitter.radiance = _color(ctx, f"{w}.emitter.radiance", obj.emitter.radiance)
        if shape == "mesh":
            if not obj.filename:
                raise ctx.error(f"{w}.filename", "a mesh needs a filename (.obj or .ply)")
            path = (base / obj.filename).resolve()
            if path.suffix.lower() not in (".obj", ".ply"):
                raise ctx.error(f"{w}.filename", f"expected an .obj or .ply file, got {path}")
            if not path.is_file():
                raise ctx.error(f"{w}.filename", f"file not found: {path}")
            obj.filename = str(path)
        objects.append(obj)
    names = [o.name for o in objects]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ctx.error("objects", f"duplicate object names {dupes}")

    # Settings checks.
    r = render
    for key in ("width", "spp"):
        _check_positive(ctx, f"render.{key}", getattr(r, key))
    if r.height is not None:
        _check_positive(ctx, "render.height", r.height)
    if r.max_depth != -1 and r.max_depth < 1:
        raise ctx.error("render.max_depth", f"must be >= 1 or -1 (unlimited), got {r.max_depth}")
    if not 0 < r.fov_deg < 180:
        raise ctx.error("render.fov_deg", f"must be in (0, 180), got {r.fov_deg}")
    if r.variant != "auto" and not r.variant.endswith("_polarized"):
        raise ctx.error(
            "render.variant", f"need 'auto' or a *_polarized variant, got {r.variant!r}"
        )
    cameras.target = _vector(ctx, "cameras.target", cameras.target, 3)
    cameras.up = _vector(ctx, "cameras.up", cameras.up, 3)
    _check_positive(ctx, "cameras.radius", cameras.radius)
    for i, g in enumerate(cameras.groups):
        w = f"cameras.groups[{i}]"
        if g.split not in SPLIT_NAMES:
            raise ctx.error(f"{w}.split", f"must be one of {SPLIT_NAMES}, got {g.split!r}")
        if g.placement not in PLACEMENTS:
            raise ctx.error(
                f"{w}.placement", f"unknown placement {g.placement!r} (known: {PLACEMENTS})"
            )
        if g.azimuths_deg is not None:
            if g.placement != "orbit":
                raise ctx.error(f"{w}.azimuths_deg", "only for placement 'orbit'")
            g.count = len(g.azimuths_deg)
        if g.count < 1:
            raise ctx.error(f"{w}.count", f"must be >= 1, got {g.count}")
        if g.spp is not None:
            _check_positive(ctx, f"{w}.spp", g.spp)
        if not -90 < g.elevation_deg < 90:
            raise ctx.error(f"{w}.elevation_deg", f"must be in (-90, 90), got {g.elevation_deg}")
        if not 0 <= g.min_elevation_deg < g.max_elevation_deg < 90:
            raise ctx.error(f"{w}.min_elevation_deg", "need 0 <= min < max < 90 degrees")
        if g.radius is not None:
            _check_positive(ctx, f"{w}.radius", g.radius)
    world_pose.euler_xyz_deg = _vector(ctx, "world_pose.euler_xyz_deg", world_pose.euler_xyz_deg, 3)
    bbox = data.get("scene_bbox")
    if bbox is not None:
        if not isinstance(bbox, list) or len(bbox) != 2:
            raise ctx.error("scene_bbox", "expected [[xmin, ymin, zmin], [xmax, ymax, zmax]]")
        bbox = [_vector(ctx, f"scene_bbox[{i}]", b, 3) for i, b in enumerate(bbox)]
        if any(hi <= lo for lo, hi in zip(*bbox, strict=True)):
            raise ctx.error("scene_bbox", f"max corner must exceed min corner, got {bbox}")
    return DatasetConfig(
        name=name,
        description=_convert(ctx, "description", str, data.get("description", "")),
        render=render,
        cameras=cameras,
        world_pose=world_pose,
        materials=materials,
        emitters=emitters,
        objects=objects,
        scene_bbox=bbox,
        source=source,
    )


def load_config(path: str | Path) -> DatasetConfig:
    """Read and validate a YAML config file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: config file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: malformed YAML: {exc}") from exc
    return parse_config(data, source=str(path), base_dir=path.parent)
