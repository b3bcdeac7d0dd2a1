"""Dataset configs: YAML → typed dataclasses, with errors that name the key and the file.

A config (``configs/data/<name>.yaml``) has these top-level sections (all but ``objects``
optional; see ``docs/datagen.md`` and the shipped presets for examples):

``name``, ``description``
``render``     width, height, spp, max_depth, seed, variant, fov_deg, spectral
               (``{bands_nm: [...], bandwidth_nm: 10}``: one image per wavelength band,
               :mod:`data_gen.spectral`)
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
``capture``    kind: stokes | dofp, sensor, exposure, full_well, read_noise, bits, seed
               (the camera model, :mod:`data_gen.capture`)

Loading, ``key.sub=value`` overrides and the type checks are :mod:`nesp_s2l2.io.config`
(OmegaConf structured configs; a new section is one more dataclass field of
:class:`DatasetConfig`). Two things stay hand-written: the ``{type: ..., params}`` plugin
specs of materials and emitters, whose parameters depend on the type (``MATERIAL_PARAMS``,
``EMITTER_PARAMS``), and the per-shape keys of objects (``SHAPES``); range checks are
:meth:`DatasetConfig.validate`.

This module has no Mitsuba import; :mod:`data_gen.scene` turns a config into a scene dict.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from data_gen.capture import CaptureConfig
from nesp_s2l2.data.spectral import check_wavelengths_nm
from nesp_s2l2.io.config import (
    NOT_A_KEY,
    OVERRIDES_SOURCE,
    ConfigError,
    apply_dotlist,
    build,
    load,
    to_plain,
)

__all__ = [
    "ConfigError",
    "RenderSettings",
    "SpectralSettings",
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
    "with_overrides",
    "MATERIAL_PARAMS",
    "EMITTER_PARAMS",
    "SHAPES",
    "PLACEMENTS",
]


PLACEMENTS = ("orbit", "upper_hemisphere", "full_sphere")
SPLIT_NAMES = ("train", "val", "test")

# Parameter kinds: "color" (number, [r, g, b], or a spectrum {wavelengths_nm: [...],
# values: [...]}: piecewise linear in the wavelength, Mitsuba's "irregular"), "float", "ior"
# (number or a Mitsuba IOR name such as "bk7"), "str", "bool".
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


# Mitsuba's spectral range (its CIE tables span 360-830 nm).
MITSUBA_NM = (360.0, 830.0)


@dataclass
class SpectralSettings:
    """Narrow-band rendering: one Stokes image per band (``render.spectral``).

    Attributes:
        bands_nm: band centres in nanometres (distinct; images and folders are named by
            them, :func:`nesp_s2l2.data.spectral.band_name`).
        bandwidth_nm: width of every band: each band's image is the mean of the Stokes
            spectrum over [centre − width/2, centre + width/2] (a box sensitivity).
    """

    bands_nm: list[float] = field(default_factory=list)
    bandwidth_nm: float = 10.0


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
        spectral: narrow-band images instead of R, G, B (:class:`SpectralSettings`).
    """

    width: int = 64
    height: int | None = None
    spp: int = 64
    max_depth: int = 8
    seed: int = 0
    variant: str = "auto"
    fov_deg: float = 40.0
    spectral: SpectralSettings | None = None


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
    capture: CaptureConfig = field(default_factory=CaptureConfig)
    source: str = field(default="<dict>", metadata=NOT_A_KEY)  # where it was read from

    def to_dict(self) -> dict[str, Any]:
        """The resolved config as plain data (written next to the dataset)."""
        return dataclasses.asdict(self)

    def to_yaml_dict(self) -> dict[str, Any]:
        """The resolved config in its YAML form (``{type: ..., params}`` plugin specs, only
        each shape's keys): :func:`parse_config` reads it back into an equal config."""
        data = to_plain(self)
        data["materials"] = {n: {"type": m.type, **m.params} for n, m in self.materials.items()}
        data["emitters"] = [{"type": e.type, **e.params} for e in self.emitters]
        data["objects"] = [
            {k: v for k, v in o.items() if k in _OBJECT_COMMON or k in SHAPES[o["shape"]]}
            for o in data["objects"]
        ]
        return data

    def validate(self) -> None:
        """Range checks that the field types cannot express (errors name key and source)."""
        r, cameras = self.render, self.cameras
        for key in ("width", "spp"):
            _check_positive(self.source, f"render.{key}", getattr(r, key))
        if r.height is not None:
            _check_positive(self.source, "render.height", r.height)
        if r.max_depth != -1 and r.max_depth < 1:
            raise _error(self.source, "render.max_depth", f"must be >= 1 or -1, got {r.max_depth}")
        if not 0 < r.fov_deg < 180:
            raise _error(self.source, "render.fov_deg", f"must be in (0, 180), got {r.fov_deg}")
        if r.variant != "auto" and not r.variant.endswith("_polarized"):
            raise _error(
                self.source,
                "render.variant",
                f"need 'auto' or a *_polarized variant, got {r.variant!r}",
            )
        if r.spectral is not None:
            _check_spectral(self.source, r.spectral)
            if self.capture.kind != "stokes":
                raise _error(
                    self.source,
                    "capture.kind",
                    f"{self.capture.kind!r} needs R, G, B images; render.spectral renders "
                    "wavelength bands (use capture.kind: stokes)",
                )
        _check_length(self.source, "cameras.target", cameras.target, 3)
        _check_length(self.source, "cameras.up", cameras.up, 3)
        _check_positive(self.source, "cameras.radius", cameras.radius)
        if not cameras.groups:
            raise _error(self.source, "cameras.groups", "need a non-empty list of camera groups")
        for i, g in enumerate(cameras.groups):
            _check_camera_group(self.source, f"cameras.groups[{i}]", g)
        _check_length(self.source, "world_pose.euler_xyz_deg", self.world_pose.euler_xyz_deg, 3)
        for key, msg in self.capture.problems():
            raise _error(self.source, f"capture.{key}", msg)
        size_problem = self.capture.size_problem(r.width, r.height or r.width)
        if size_problem:
            raise _error(self.source, "capture.sensor", size_problem)
        if not self.objects:
            raise _error(self.source, "objects", "need a non-empty list of objects")
        for i, obj in enumerate(self.objects):
            _check_object(self.source, f"objects[{i}]", obj, self.materials)
        names = [o.name for o in self.objects]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise _error(self.source, "objects", f"duplicate object names {dupes}")
        if self.scene_bbox is not None:
            bbox = self.scene_bbox
            if len(bbox) != 2:
                raise _error(
                    self.source, "scene_bbox", "expected [[xmin, ymin, zmin], [xmax, ymax, zmax]]"
                )
            for i, corner in enumerate(bbox):
                _check_length(self.source, f"scene_bbox[{i}]", corner, 3)
            if any(hi <= lo for lo, hi in zip(*bbox, strict=True)):
                raise _error(self.source, "scene_bbox", f"max corner must exceed min, got {bbox}")
        _check_finite(self.source, "", self)


def _error(source: str, where: str, msg: str) -> ConfigError:
    return ConfigError(f"{source}: {where}: {msg}")


def _number(source: str, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _error(source, where, f"expected a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise _error(source, where, f"expected a finite number, got {value!r}")
    return float(value)


def _vector(source: str, where: str, value: Any, n: int) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise _error(source, where, f"expected a list of {n} numbers, got {value!r}")
    return [_number(source, f"{where}[{i}]", v) for i, v in enumerate(value)]


def _nm_list(source: str, where: str, value: Any) -> list[float]:
    """A list of wavelengths in nm (errors name the key; mixed units are refused)."""
    if not isinstance(value, (list, tuple)) or not value:
        raise _error(
            source, where, f"expected a non-empty list of wavelengths in nm, got {value!r}"
        )
    try:
        return check_wavelengths_nm(list(value), where)
    except ValueError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _check_spectral(source: str, spec: SpectralSettings) -> None:
    w = "render.spectral"
    bands = _nm_list(source, f"{w}.bands_nm", spec.bands_nm)
    if len(set(bands)) != len(bands):
        raise _error(source, f"{w}.bands_nm", f"bands must be distinct, got {bands}")
    if not spec.bandwidth_nm > 0:
        raise _error(source, f"{w}.bandwidth_nm", f"must be > 0 nm, got {spec.bandwidth_nm}")
    lo, hi = MITSUBA_NM
    for i, c in enumerate(bands):
        a, b = c - 0.5 * spec.bandwidth_nm, c + 0.5 * spec.bandwidth_nm
        if a < lo or b > hi:
            raise _error(
                source,
                f"{w}.bands_nm[{i}]",
                f"band [{a:g}, {b:g}] nm leaves Mitsuba's spectral range [{lo:g}, {hi:g}] nm",
            )


def _spectrum_table(source: str, where: str, value: dict) -> dict[str, list[float]]:
    """``{wavelengths_nm: [...], values: [...]}``: increasing nm inside Mitsuba's range,
    values >= 0, equal lengths (>= 2)."""
    keys = {"wavelengths_nm", "values"}
    if set(value) != keys:
        raise _error(
            source, where, f"a spectrum needs exactly the keys {sorted(keys)}, got {sorted(value)}"
        )
    nm = _nm_list(source, f"{where}.wavelengths_nm", value["wavelengths_nm"])
    vals = value["values"]
    if not isinstance(vals, (list, tuple)) or len(vals) != len(nm) or len(nm) < 2:
        raise _error(
            source,
            f"{where}.values",
            f"need one value per wavelength ({len(nm)}, at least 2), got {vals!r}",
        )
    vals = [_number(source, f"{where}.values[{i}]", v) for i, v in enumerate(vals)]
    if any(b <= a for a, b in zip(nm[:-1], nm[1:], strict=True)):
        raise _error(source, f"{where}.wavelengths_nm", f"must increase, got {nm}")
    if nm[0] < MITSUBA_NM[0] or nm[-1] > MITSUBA_NM[1]:
        raise _error(
            source,
            f"{where}.wavelengths_nm",
            f"must lie in Mitsuba's spectral range {list(MITSUBA_NM)} nm, got {nm}",
        )
    if min(vals) < 0:
        raise _error(source, f"{where}.values", f"must be >= 0, got {vals}")
    return {"wavelengths_nm": nm, "values": vals}


def _color(source: str, where: str, value: Any) -> float | list[float] | dict:
    """A colour: a number, [r, g, b] or a spectrum ``{wavelengths_nm, values}``, all >= 0."""
    if isinstance(value, dict):
        return _spectrum_table(source, where, value)
    if isinstance(value, (list, tuple)):
        color = _vector(source, where, value, 3)
        if min(color) < 0:
            raise _error(source, where, f"colour values must be >= 0, got {color}")
        return color
    if _number(source, where, value) < 0:
        raise _error(source, where, f"must be >= 0, got {value}")
    return float(value)


def _check_length(source: str, where: str, value: list[float], n: int) -> None:
    if len(value) != n:
        raise _error(source, where, f"expected a list of {n} numbers, got {value!r}")


def _check_positive(source: str, where: str, value: float) -> None:
    if value <= 0:
        raise _error(source, where, f"must be > 0, got {value}")


def _check_finite(source: str, where: str, value: Any) -> None:
    """Every float of a config dataclass tree is finite (no .inf / .nan)."""
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            _check_finite(source, f"{where}.{f.name}" if where else f.name, getattr(value, f.name))
    elif isinstance(value, (list, dict)):
        items = value.items() if isinstance(value, dict) else enumerate(value)
        for k, v in items:
            _check_finite(source, f"{where}.{k}" if isinstance(value, dict) else f"{where}[{k}]", v)
    elif isinstance(value, float) and not math.isfinite(value):
        raise _error(source, where, f"expected a finite number, got {value!r}")


def _check_camera_group(source: str, w: str, g: CameraGroup) -> None:
    if g.split not in SPLIT_NAMES:
        raise _error(source, f"{w}.split", f"must be one of {SPLIT_NAMES}, got {g.split!r}")
    if g.placement not in PLACEMENTS:
        raise _error(
            source, f"{w}.placement", f"unknown placement {g.placement!r} (known: {PLACEMENTS})"
        )
    if g.azimuths_deg is not None and g.placement != "orbit":
        raise _error(source, f"{w}.azimuths_deg", "only for placement 'orbit'")
    if g.count < 1:
        raise _error(source, f"{w}.count", f"must be >= 1, got {g.count}")
    if g.spp is not None:
        _check_positive(source, f"{w}.spp", g.spp)
    if not -90 < g.elevation_deg < 90:
        raise _error(source, f"{w}.elevation_deg", f"must be in (-90, 90), got {g.elevation_deg}")
    if not 0 <= g.min_elevation_deg < g.max_elevation_deg < 90:
        raise _error(source, f"{w}.min_elevation_deg", "need 0 <= min < max < 90 degrees")
    if g.radius is not None:
        _check_positive(source, f"{w}.radius", g.radius)


def _check_object(source: str, w: str, obj: SceneObject, materials: dict[str, Material]) -> None:
    _check_length(source, f"{w}.center", obj.center, 3)
    _check_length(source, f"{w}.euler_xyz_deg", obj.euler_xyz_deg, 3)
    if obj.size is not None:
        _check_length(source, f"{w}.size", obj.size, 3 if obj.shape == "box" else 2)
    for key in ("radius", "length", "major_radius", "minor_radius", "scale"):
        _check_positive(source, f"{w}.{key}", getattr(obj, key))
    if obj.material is not None and obj.material not in materials:
        raise _error(
            source,
            f"{w}.material",
            f"unknown material {obj.material!r} (defined: {sorted(materials)})",
        )
    if obj.emitter is not None:
        obj.emitter.radiance = _color(source, f"{w}.emitter.radiance", obj.emitter.radiance)
    if obj.shape == "mesh":
        path = Path(obj.filename or "")
        if not obj.filename or path.suffix.lower() not in (".obj", ".ply"):
            raise _error(source, f"{w}.filename", f"a mesh needs an .obj or .ply file, got {path}")
        if not path.is_file():
            raise _error(source, f"{w}.filename", f"file not found: {path}")


def _typed_plugin(source: str, where: str, kind: str, table: dict, spec: Any, base: Path):
    """A ``{type: ..., params...}`` mapping checked against ``table`` (type → parameter
    schema): returns (type, typed params); errors name ``where`` and the known types."""
    if not isinstance(spec, dict) or "type" not in spec:
        raise _error(source, where, "expected a mapping with a 'type'")
    spec = dict(spec)
    ptype = spec.pop("type")
    if ptype not in table:
        raise _error(source, f"{where}.type", f"unknown {kind} {ptype!r} (known: {sorted(table)})")
    schema = table[ptype]
    params: dict[str, Any] = {}
    for key, value in spec.items():
        w = f"{where}.{key}"
        if key not in schema:
            raise _error(source, w, f"unknown key (allowed: {sorted(schema)})")
        kind_ = schema[key]
        if kind_ == "color":
            params[key] = _color(source, w, value)
        elif kind_ == "float":
            params[key] = _number(source, w, value)
        elif kind_ == "vec3":
            params[key] = _vector(source, w, value, 3)
        elif kind_ == "ior":
            params[key] = value if isinstance(value, str) else _number(source, w, value)
        elif not isinstance(value, bool if kind_ == "bool" else str):
            raise _error(source, w, f"expected {kind_}, got {value!r}")
        elif kind_ == "path":
            path = (base / value).resolve()
            if not path.is_file():
                raise _error(source, w, f"file not found: {path}")
            params[key] = str(path)
        else:
            params[key] = value
    return ptype, params


def _check_object_keys(source: str, objects: Any) -> None:
    """Each object names a known shape and only that shape's keys (``SHAPES``)."""
    for i, spec in enumerate(objects if isinstance(objects, list) else []):
        w = f"objects[{i}]"
        if not isinstance(spec, dict) or "shape" not in spec:
            raise _error(source, w, "expected a mapping with a 'shape'")
        shape = spec["shape"]
        if shape not in SHAPES:
            raise _error(source, f"{w}.shape", f"unknown shape {shape!r} (known: {sorted(SHAPES)})")
        allowed = set(SHAPES[shape]) | set(_OBJECT_COMMON)
        for key in spec:
            if key not in allowed:
                raise _error(
                    source,
                    f"{w}.{key}",
                    f"unknown key for shape {shape!r} (allowed: {sorted(allowed)})",
                )


def parse_config(data: Any, source: str = "<dict>", base_dir: Path | None = None) -> DatasetConfig:
    """Validate a config mapping (as read from YAML) into a :class:`DatasetConfig`.

    Relative file names (meshes, env maps) are resolved against ``base_dir`` (default: the
    current folder).
    """
    base = base_dir or Path.cwd()
    if not isinstance(data, dict):
        raise _error(source, "<top>", f"expected a mapping of sections, got {type(data).__name__}")
    mats_raw = data.get("materials") or {}
    if not isinstance(mats_raw, dict):
        raise _error(source, "materials", "expected a mapping name -> {type: ..., ...}")
    materials = {
        str(name): Material(
            str(name),
            *_typed_plugin(source, f"materials.{name}", "material", MATERIAL_PARAMS, spec, base),
        )
        for name, spec in mats_raw.items()
    }
    emitters = [
        Emitter(*_typed_plugin(source, f"emitters[{i}]", "emitter", EMITTER_PARAMS, spec, base))
        for i, spec in enumerate(data.get("emitters") or [])
    ]
    _check_object_keys(source, data.get("objects"))
    plain = {k: v for k, v in data.items() if k not in ("materials", "emitters")}
    cfg = build(DatasetConfig, plain, source)
    cfg.materials, cfg.emitters, cfg.source = materials, emitters, source
    for i, obj in enumerate(cfg.objects):
        obj.name = obj.name or f"{obj.shape}_{i}"
        if obj.shape == "mesh" and obj.filename:
            obj.filename = str((base / obj.filename).resolve())
    for g in cfg.cameras.groups:
        if g.azimuths_deg is not None:
            g.count = len(g.azimuths_deg)
    cfg.validate()
    return cfg


def load_config(path: str | Path, overrides: Sequence[str] | None = None) -> DatasetConfig:
    """Read and validate a YAML config file, with ``key.sub=value`` overrides (relative file
    names inside it are resolved against its folder)."""
    path = Path(path)
    return load(path, overrides, lambda data, source: parse_config(data, source, path.parent))


def with_overrides(cfg: DatasetConfig, overrides: Sequence[str]) -> DatasetConfig:
    """A new config: ``cfg`` with ``key.sub=value`` overrides (errors name the key)."""
    source = cfg.source
    if overrides and not source.endswith(OVERRIDES_SOURCE):
        source = f"{source} + {OVERRIDES_SOURCE}"
    return parse_config(apply_dotlist(cfg.to_yaml_dict(), overrides, source), source)
