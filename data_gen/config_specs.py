"""The plugin specs of a dataset config: materials, emitters and objects, each a pydantic
union discriminated by its ``type`` (materials, emitters) or ``shape`` (objects), so a spec
takes exactly its kind's keys, and colours (a number, ``[r, g, b]`` or a spectrum).

Every parameter a material or emitter leaves out (None) is left to Mitsuba's default; its
``params`` are the ones given. Relative file names (meshes, env maps) are resolved against
the folder in the validation context's ``base`` (the config file's folder) and must exist.

Reflectances of ``diffuse`` (``reflectance``) and ``plastic`` / ``pplastic``
(``diffuse_reflectance``) may be textures instead of colours: Mitsuba's ``checkerboard``, or
a ``bitmap`` read from a file or generated from a ``noise`` spec (:mod:`data_gen.textures`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Discriminator, Field, Tag, ValidationInfo, model_validator

from nesp_s2l2.data.config import WavelengthsNm
from nesp_s2l2.io.config import Schema, config_problem

__all__ = [
    "MITSUBA_NM",
    "Spectrum",
    "Color",
    "Checkerboard",
    "NoiseSpec",
    "Bitmap",
    "Texture",
    "TEXTURE_TYPES",
    "ColorOrTexture",
    "Material",
    "MATERIAL_TYPES",
    "Emitter",
    "EMITTER_TYPES",
    "AreaEmitter",
    "SceneObject",
    "SHAPE_TYPES",
    "LEGACY_OBJECT_KEYS",
]

# Mitsuba's spectral range (its CIE tables span 360-830 nm).
MITSUBA_NM = (360.0, 830.0)

NonNegative = Annotated[float, Field(ge=0)]
Positive = Annotated[float, Field(gt=0)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Ior = float | str  # a number or a Mitsuba IOR name such as "bk7"


def _existing_file(name: str, info: ValidationInfo) -> str:
    path = (Path((info.context or {}).get("base", ".")) / name).resolve()
    if not path.is_file():
        raise ValueError(f"file not found: {path}")
    return str(path)


ExistingFile = Annotated[str, AfterValidator(_existing_file)]


class Spectrum(Schema):
    """A spectrum, piecewise linear in the wavelength (Mitsuba's ``irregular``): increasing
    wavelengths inside Mitsuba's range, one value >= 0 each, at least two."""

    wavelengths_nm: WavelengthsNm
    values: list[NonNegative]

    @model_validator(mode="after")
    def _table(self) -> Spectrum:
        nm, n = self.wavelengths_nm, len(self.wavelengths_nm)
        if len(self.values) != n or n < 2:
            why = f"need one value per wavelength ({n}, at least 2), got {self.values}"
            raise config_problem("values", why)
        if any(b <= a for a, b in zip(nm[:-1], nm[1:], strict=True)):
            raise config_problem("wavelengths_nm", f"must increase, got {nm}")
        if nm[0] < MITSUBA_NM[0] or nm[-1] > MITSUBA_NM[1]:
            why = f"must lie in Mitsuba's spectral range {list(MITSUBA_NM)} nm, got {nm}"
            raise config_problem("wavelengths_nm", why)
        return self


Color = NonNegative | Annotated[list[NonNegative], Field(min_length=3, max_length=3)] | Spectrum

# ------------------------------------------------------------------ textures
# Texture coordinates are multiplied by ``scale`` (one number, or [su, sv]) before the lookup:
# Mitsuba's ``to_uv`` transform. Rectangles span uv [0, 1]^2 over the whole shape, spheres
# u = azimuth / 2π, v = polar angle / π, boxes [0, 1]^2 on each face.
UvScale = Positive | Annotated[list[Positive], Field(min_length=2, max_length=2)]


class Checkerboard(Schema):
    """Mitsuba's ``checkerboard``: with (u, v) the scaled texture coordinates, ``color0``
    where frac(u) and frac(v) lie on the same side of ½, ``color1`` elsewhere (2 × 2
    squares per unit of u and v)."""

    type: Literal["checkerboard"]
    color0: Color = 0.4
    color1: Color = 0.2
    scale: UvScale = 1.0


class NoiseSpec(Schema):
    """A procedural colour texture (:func:`data_gen.textures.noise_texture`): fractal value
    noise, the same pixels for the same keys on every machine, tileable (no seam where it
    repeats).

    Attributes:
        resolution: pixels along each side of the square image.
        seed: random seed of the lattice values.
        octaves: number of noise layers; layer k has ``cells`` · 2^k lattice cells across.
        cells: lattice cells across the coarsest layer.
        persistence: amplitude ratio of each layer to the one before (detail strength).
        mean: mean linear reflectance of every channel.
        contrast: standard deviation of the reflectance relative to ``mean`` (before the
            clip to [0.01, 0.99]).
        saturation: 0 grey noise, 1 independent noise per colour channel.
    """

    resolution: int = Field(512, ge=8, le=8192)
    seed: int = 0
    octaves: int = Field(6, ge=1, le=12)
    cells: int = Field(4, ge=1)
    persistence: float = Field(0.6, gt=0, le=1)
    mean: float = Field(0.45, gt=0, lt=1)
    contrast: float = Field(0.5, ge=0)
    saturation: float = Field(0.4, ge=0, le=1)

    @model_validator(mode="after")
    def _fits(self) -> NoiseSpec:
        finest = self.cells * 2 ** (self.octaves - 1)
        if 2 * finest > self.resolution:
            why = (
                f"the finest layer has {finest} cells across, more than resolution / 2 = "
                f"{self.resolution // 2} (fewer octaves or cells, or a larger resolution)"
            )
            raise config_problem("octaves", why)
        return self


class Bitmap(Schema):
    """Mitsuba's ``bitmap``: an image file (PNG, JPEG, EXR, ...; relative to the config's
    folder) or a generated ``noise`` texture, exactly one of them. 8-bit files are sRGB-
    encoded and linearized unless ``raw: true`` (Mitsuba's rule; EXRs are linear); a
    generated texture is linear reflectance."""

    type: Literal["bitmap"]
    filename: ExistingFile | None = None
    noise: NoiseSpec | None = None
    scale: UvScale = 1.0
    raw: bool | None = None
    filter_type: Literal["bilinear", "nearest"] | None = None
    wrap_mode: Literal["repeat", "mirror", "clamp"] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> Bitmap:
        if (self.filename is None) == (self.noise is None):
            raise config_problem("filename", "give exactly one of filename and noise")
        if self.noise is not None and self.raw is not None:
            raise config_problem("raw", "only for a filename (a noise texture is linear)")
        return self


TEXTURE_TYPES = ("checkerboard", "bitmap")
Texture = Annotated[Checkerboard | Bitmap, Field(discriminator="type")]


def _colour_or_texture(value: Any) -> str:
    """Which member of :data:`ColorOrTexture` a value is: a mapping with a ``type`` (or a
    texture model) is a texture, anything else a colour."""
    if isinstance(value, dict):
        return "texture" if "type" in value else "color"
    return "texture" if isinstance(value, Checkerboard | Bitmap) else "color"


ColorOrTexture = Annotated[
    Annotated[Color, Tag("color")] | Annotated[Texture, Tag("texture")],
    Discriminator(_colour_or_texture),
]


class _Plugin(Schema):
    @property
    def params(self) -> dict[str, Any]:
        """The parameters given (all but ``type``), as plain data."""
        return self.model_dump(exclude={"type"}, exclude_none=True)


# ------------------------------------------------------------------ materials
class Diffuse(_Plugin):
    type: Literal["diffuse"]
    reflectance: ColorOrTexture | None = None


class Plastic(_Plugin):
    type: Literal["plastic"]
    diffuse_reflectance: ColorOrTexture | None = None
    specular_reflectance: Color | None = None
    int_ior: Ior | None = None
    ext_ior: Ior | None = None
    nonlinear: bool | None = None


class PPlastic(_Plugin):
    type: Literal["pplastic"]
    diffuse_reflectance: ColorOrTexture | None = None
    specular_reflectance: Color | None = None
    alpha: float | None = None
    int_ior: Ior | None = None
    ext_ior: Ior | None = None


class Conductor(_Plugin):
    type: Literal["conductor"]
    material: str | None = None  # a Mitsuba conductor name (Al, Au, ...), or eta and k
    eta: Color | None = None
    k: Color | None = None
    specular_reflectance: Color | None = None


class RoughConductor(Conductor):
    type: Literal["roughconductor"]
    alpha: float | None = None
    distribution: str | None = None


class Dielectric(_Plugin):
    type: Literal["dielectric"]
    int_ior: Ior | None = None
    ext_ior: Ior | None = None
    specular_reflectance: Color | None = None
    specular_transmittance: Color | None = None


class RoughDielectric(Dielectric):
    type: Literal["roughdielectric"]
    alpha: float | None = None
    distribution: str | None = None


class Polarizer(_Plugin):
    """Ideal linear polarizer sheet; transmission axis at theta_deg from the surface's first
    tangent (on a sphere: the horizontal e_phi direction)."""

    type: Literal["polarizer"]
    theta_deg: float | None = None
    transmittance: float | None = None
    polarizing: bool | None = None


MATERIAL_TYPES = (
    Diffuse,
    Plastic,
    PPlastic,
    Conductor,
    RoughConductor,
    Dielectric,
    RoughDielectric,
    Polarizer,
)
Material = Annotated[
    Diffuse
    | Plastic
    | PPlastic
    | Conductor
    | RoughConductor
    | Dielectric
    | RoughDielectric
    | Polarizer,
    Field(discriminator="type"),
]


# ------------------------------------------------------------------ emitters
class ConstantEmitter(_Plugin):
    type: Literal["constant"]
    radiance: Color | None = None


class EnvmapEmitter(_Plugin):
    type: Literal["envmap"]
    filename: ExistingFile  # an equirectangular EXR, +z up (the θφ pole)
    scale: float | None = None
    euler_xyz_deg: Vec3 | None = None  # its rotation in the world (before world_pose)


class DirectionalEmitter(_Plugin):
    type: Literal["directional"]
    direction: Vec3 | None = None  # direction the light travels (default straight down)
    irradiance: Color | None = None


EMITTER_TYPES = (ConstantEmitter, EnvmapEmitter, DirectionalEmitter)
Emitter = Annotated[
    ConstantEmitter | EnvmapEmitter | DirectionalEmitter, Field(discriminator="type")
]


# ------------------------------------------------------------------ objects
class AreaEmitter(Schema):
    radiance: Color = 1.0


class _Object(Schema):
    """Keys of every shape; unspecified geometry uses defaults (centre 0, radius 1, size 1,
    no rotation). ``background`` objects (e.g. a polarizer dome, a light) are left out of the
    automatic scene_bbox; ``name`` defaults to ``<shape>_<index>``."""

    name: str = ""
    material: str | None = None  # a key of the config's materials
    emitter: AreaEmitter | None = None
    background: bool = False
    flip_normals: bool = False
    center: Vec3 = [0.0, 0.0, 0.0]


class _Rotated(_Object):
    euler_xyz_deg: Vec3 = [0.0, 0.0, 0.0]  # rotation about its centre (x, then y, then z)


class Sphere(_Object):
    shape: Literal["sphere"]
    radius: Positive = 1.0


class Box(_Rotated):
    shape: Literal["box"]
    size: Vec3 | None = None  # edge lengths (default 1)


class Rectangle(_Rotated):
    shape: Literal["rectangle"]
    size: Annotated[list[float], Field(min_length=2, max_length=2)] | None = None


class Disk(_Rotated):
    shape: Literal["disk"]
    radius: Positive = 1.0


class Cylinder(_Rotated):
    shape: Literal["cylinder"]
    radius: Positive = 1.0
    length: Positive = 1.0


class Torus(_Rotated):
    shape: Literal["torus"]
    major_radius: Positive = 1.0
    minor_radius: Positive = 0.25


class Mesh(_Rotated):
    shape: Literal["mesh"]
    filename: Annotated[ExistingFile, Field(pattern=r"(?i)\.(obj|ply)$")]
    scale: Positive = 1.0


SHAPE_TYPES = (Sphere, Box, Rectangle, Disk, Cylinder, Torus, Mesh)
SceneObject = Annotated[
    Sphere | Box | Rectangle | Disk | Cylinder | Torus | Mesh, Field(discriminator="shape")
]

# Every object key with its default, as one flat record held them before the shapes had
# their own schemas: the dataset fingerprint (``DatasetConfig.to_dict``) keeps this form.
LEGACY_OBJECT_KEYS: dict[str, Any] = {
    "filename": None,
    "size": None,
    "length": 1.0,
    "major_radius": 1.0,
    "minor_radius": 0.25,
    "radius": 1.0,
    "scale": 1.0,
    "euler_xyz_deg": [0.0, 0.0, 0.0],
}
