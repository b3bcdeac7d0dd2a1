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
               roughdielectric | diffuse | polarizer, <type's parameters>}; diffuse
               reflectances may be textures ({type: checkerboard | bitmap, ...})
``emitters``   [{type: constant | envmap | directional, ...}]  (area lights: ``emitter`` on
               an object)
``objects``    [{shape: sphere | box | rectangle | disk | cylinder | torus | mesh, material,
               geometry keys, emitter, background}]
``scene_bbox`` [[xmin, ymin, zmin], [xmax, ymax, zmax]] (default: union of the non-background
               objects' boxes)
``capture``    kind: stokes | dofp, sensor, exposure, full_well, read_noise, bits, seed
               (the camera model, :mod:`data_gen.capture`)

Every section is a pydantic schema (:class:`nesp_s2l2.io.config.Schema`; a new section is
one more field of :class:`DatasetConfig`): types, ranges and choices are field constraints,
the checks across fields are the schemas' validators. Materials, emitters and objects are
unions discriminated by ``type`` / ``shape`` (:mod:`data_gen.config_specs`), so each takes
exactly its kind's keys. Loading, ``key.sub=value`` overrides and the one-line errors
(file, key path, bad value) are :mod:`nesp_s2l2.io.config`.

This module has no Mitsuba import; :mod:`data_gen.scene` turns a config into a scene dict.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from data_gen.capture import CaptureConfig
from data_gen.config_specs import (
    LEGACY_OBJECT_KEYS,
    MITSUBA_NM,
    AreaEmitter,
    Emitter,
    Material,
    SceneObject,
)
from nesp_s2l2.data.config import WavelengthsNm
from nesp_s2l2.io.config import (
    OVERRIDES_SOURCE,
    ConfigError,
    Schema,
    apply_dotlist,
    build,
    config_problem,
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
    "load_dataset_config",
    "parse_config",
    "with_overrides",
    "PLACEMENTS",
    "MITSUBA_NM",
]


PLACEMENTS = ("orbit", "upper_hemisphere", "full_sphere")
SPLIT_NAMES = ("train", "val", "test")
# Mitsuba pixel samplers; multijitter rounds other sample counts up to a product a·b, so
# its counts must be squares to be rendered as written.
SAMPLERS = ("independent", "multijitter")
SQUARE_SPP_SAMPLERS = ("multijitter",)
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class SpectralSettings(Schema):
    """Narrow-band rendering: one Stokes image per band (``render.spectral``).

    Attributes:
        bands_nm: band centres in nanometres (distinct; images and folders are named by
            them, :func:`nesp_s2l2.data.spectral.band_name`).
        bandwidth_nm: width of every band: each band's image is the mean of the Stokes
            spectrum over [centre − width/2, centre + width/2] (a box sensitivity).
    """

    bands_nm: WavelengthsNm
    bandwidth_nm: float = Field(10.0, gt=0)

    @model_validator(mode="after")
    def _bands(self) -> SpectralSettings:
        bands, (lo, hi) = self.bands_nm, MITSUBA_NM
        if len(set(bands)) != len(bands):
            raise config_problem("bands_nm", f"bands must be distinct, got {bands}")
        for i, c in enumerate(bands):
            a, b = c - 0.5 * self.bandwidth_nm, c + 0.5 * self.bandwidth_nm
            if a < lo or b > hi:
                why = f"band [{a:g}, {b:g}] nm leaves Mitsuba's spectral range [{lo:g}, {hi:g}] nm"
                raise config_problem(f"bands_nm[{i}]", why)
        return self


class RenderSettings(Schema):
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
        sampler: Mitsuba's pixel sampler: ``independent`` (uniform random samples) or
            ``multijitter`` (jittered strata, Kensler 2013; every ``spp`` a square number).
            The same images, less Monte-Carlo noise per sample: on the seam demo's test view
            multijitter at 256 spp is less noisy than independent at 1024 (docs/datagen.md).
    """

    width: int = Field(64, gt=0)
    height: int | None = Field(None, gt=0)
    spp: int = Field(64, gt=0)
    max_depth: int = Field(8, ge=-1)
    seed: int = 0
    variant: str = Field("auto", pattern=r"^(auto|\w+_polarized)$")
    fov_deg: float = Field(40.0, gt=0, lt=180)
    spectral: SpectralSettings | None = None
    sampler: Literal[SAMPLERS] = "independent"

    @model_validator(mode="after")
    def _depth(self) -> RenderSettings:
        if self.max_depth == 0:
            raise config_problem("max_depth", "must be >= 1 or -1, got 0")
        return self


class CameraGroup(Schema):
    """A set of cameras of one split, all looking at ``CameraSettings.target`` (or ``target``).

    Attributes:
        split: ``train``, ``val`` or ``test``.
        placement: ``orbit`` (ring at ``elevation_deg``, azimuths evenly spaced from
            ``azimuth_offset_deg``, or the explicit ``azimuths_deg``), ``upper_hemisphere``
            (Fibonacci points with elevation in [min_elevation_deg, max_elevation_deg]),
            ``full_sphere`` (Fibonacci points on the whole sphere, poles excluded).
        count: number of cameras (ignored when ``azimuths_deg`` is given).
        radius: distance to the target (default ``CameraSettings.radius``).
        target: the point these cameras look at (default ``CameraSettings.target``): e.g.
            cameras next to a ring of others that look across the horizon instead.
        roll_deg: rotation of each camera about its own viewing axis (right-handed about
            the camera's back axis: positive turns its right vector towards its up vector,
            so the content turns clockwise in the image); the paper's Fig. 14.
        spp: samples per pixel of these views (default ``render.spp``): e.g. test views at
            more spp than the training views, so their Monte-Carlo noise caps the measured
            PSNR less.
    """

    split: Literal[SPLIT_NAMES] = "train"
    placement: Literal[PLACEMENTS] = "orbit"
    count: int = Field(8, gt=0)
    elevation_deg: float = Field(0.0, gt=-90, lt=90)
    azimuth_offset_deg: float = 0.0
    azimuths_deg: list[float] | None = None
    min_elevation_deg: float = Field(5.0, ge=0)
    max_elevation_deg: float = Field(80.0, lt=90)
    radius: float | None = Field(None, gt=0)
    target: Vec3 | None = None
    roll_deg: float = 0.0
    spp: int | None = Field(None, gt=0)

    @model_validator(mode="after")
    def _placement(self) -> CameraGroup:
        if self.azimuths_deg is not None:
            if self.placement != "orbit":
                raise config_problem("azimuths_deg", "only for placement 'orbit'")
            self.count = len(self.azimuths_deg)
        if not self.min_elevation_deg < self.max_elevation_deg:
            raise config_problem("min_elevation_deg", "need 0 <= min < max < 90 degrees")
        return self


class CameraSettings(Schema):
    target: Vec3 = [0.0, 0.0, 0.0]
    up: Vec3 = [0.0, 0.0, 1.0]
    radius: float = Field(4.0, gt=0)
    groups: Annotated[list[CameraGroup], Field(min_length=1)]


class WorldPose(Schema):
    """Rotation R applied to the scene and the cameras together (x, then y, then z, about the
    fixed world axes: R = Rz · Ry · Rx)."""

    euler_xyz_deg: Vec3 = [0.0, 0.0, 0.0]


class DatasetConfig(Schema):
    name: str
    description: str = ""
    render: RenderSettings = RenderSettings()
    cameras: CameraSettings
    world_pose: WorldPose = WorldPose()
    materials: dict[str, Material] = {}
    emitters: list[Emitter] = []
    objects: Annotated[list[SceneObject], Field(min_length=1)]
    scene_bbox: Annotated[list[Vec3], Field(min_length=2, max_length=2)] | None = None
    capture: CaptureConfig = CaptureConfig()
    source: str = Field("<dict>", exclude=True)  # where it was read from (not a YAML key)

    @model_validator(mode="after")
    def _consistent(self) -> DatasetConfig:
        if self.render.spectral is not None and self.capture.kind != "stokes":
            why = f"{self.capture.kind!r} needs R, G, B images; render.spectral renders "
            raise config_problem("capture.kind", why + "wavelength bands (use kind: stokes)")
        r = self.render
        size_problem = self.capture.size_problem(r.width, r.height or r.width)
        if size_problem:
            raise config_problem("capture.sensor", size_problem)
        if r.sampler in SQUARE_SPP_SAMPLERS:
            counts = {"render.spp": r.spp}
            for i, group in enumerate(self.cameras.groups):
                if group.spp is not None:
                    counts[f"cameras.groups[{i}].spp"] = group.spp
            for key, spp in counts.items():
                if math.isqrt(spp) ** 2 != spp:
                    k = math.isqrt(spp)
                    why = f"the {r.sampler} sampler needs a square sample count "
                    raise config_problem(key, why + f"({k * k} or {(k + 1) ** 2}), got {spp}")
        for i, obj in enumerate(self.objects):
            obj.name = obj.name or f"{obj.shape}_{i}"
            if obj.material is not None and obj.material not in self.materials:
                why = f"unknown material {obj.material!r} (defined: {sorted(self.materials)})"
                raise config_problem(f"objects[{i}].material", why)
        names = [o.name for o in self.objects]
        if len(set(names)) < len(names):
            dupes = sorted({n for n in names if names.count(n) > 1})
            raise config_problem("objects", f"duplicate object names {dupes}")
        bbox = self.scene_bbox
        if bbox is not None and any(hi <= lo for lo, hi in zip(*bbox, strict=True)):
            raise config_problem("scene_bbox", f"max corner must exceed min, got {bbox}")
        return self

    def to_dict(self) -> dict[str, Any]:
        """The resolved config as plain data in the one-record-per-object form the dataset
        fingerprint has always hashed (written next to the dataset)."""
        data = {**self.model_dump(), "source": self.source}
        data["materials"] = {
            n: {"name": n, "type": m.type, "params": m.params} for n, m in self.materials.items()
        }
        data["emitters"] = [{"type": e.type, "params": e.params} for e in self.emitters]
        data["objects"] = [{**LEGACY_OBJECT_KEYS, **o} for o in data["objects"]]
        # Keys newer than the form are left out at their defaults (the old fingerprints stay):
        for group in data["cameras"]["groups"]:  # a group's own target
            if group["target"] is None:
                del group["target"]
        if data["render"]["sampler"] == "independent":  # the pixel sampler
            del data["render"]["sampler"]
        return data

    def to_yaml_dict(self) -> dict[str, Any]:
        """The resolved config in its YAML form (materials and emitters with only the
        parameters given): :func:`parse_config` reads it back into an equal config."""
        data = to_plain(self)
        data["materials"] = {n: {"type": m.type, **m.params} for n, m in self.materials.items()}
        data["emitters"] = [{"type": e.type, **e.params} for e in self.emitters]
        return data


def parse_config(data: Any, source: str = "<dict>", base_dir: Path | None = None) -> DatasetConfig:
    """Validate a config mapping (as read from YAML) into a :class:`DatasetConfig`.

    Relative file names (meshes, env maps) are resolved against ``base_dir`` (default: the
    current folder).
    """
    cfg = build(DatasetConfig, data, source, context={"base": base_dir or Path.cwd()})
    cfg.source = source
    return cfg


def load_dataset_config(path: str | Path, overrides: Sequence[str] | None = None) -> DatasetConfig:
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
