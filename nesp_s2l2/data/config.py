"""The dataset section of an experiment config (``data:``): which folder, which splits and
images, which channels or wavelength bands. Each field's comment is the meaning of that YAML
key; :class:`nesp_s2l2.train.config.ExperimentConfig` gathers it with the other sections.
Relative ``root`` / ``generate`` paths are resolved against the current working directory."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, Field, model_validator

from nesp_s2l2.data.dofp import PATTERNS
from nesp_s2l2.data.formats import DETECT_ORDER, reader_options
from nesp_s2l2.data.spectral import check_wavelengths_nm
from nesp_s2l2.data.types import IMAGE_KEYS
from nesp_s2l2.data.world import check_world
from nesp_s2l2.io.config import Schema, config_problem

__all__ = ["DataConfig", "WavelengthsNm"]

# A non-empty list of wavelengths in nanometres (units checked: a list mixing nm with µm or m
# values is refused, :func:`nesp_s2l2.data.spectral.check_wavelengths_nm`).
WavelengthsNm = Annotated[
    list[float], Field(min_length=1), AfterValidator(lambda v: check_wavelengths_nm(v, ""))
]


class DataConfig(Schema):
    root: str = "data/singularity"  # dataset folder (transforms*.json + EXRs)
    generate: str | None = None  # nesp-datagen config that creates `root` when it is missing
    train_split: str = "train"  # split the model is fitted to
    eval_split: str = "test"  # split of the final metrics
    # Frame key naming the training images: file_path (Stokes EXRs; raw DoFP mosaics when the
    # files are .png/.tif, as in a real camera's folder) or raw_file_path (the simulated
    # sensor mosaics of a dataset generated with capture.kind: dofp).
    image_key: Literal[IMAGE_KEYS] = "file_path"
    # Frame key of the other splits' images (None: image_key); file_path scores a simulated
    # capture against its clean Stokes EXRs (in the sensor's colour channels).
    eval_image_key: Literal[IMAGE_KEYS] | None = None
    # Layout of root: auto (detected), nesp (ours), another project's: nespof, pandora,
    # nersp, neisf, pisr, or angles (images per polarizer angle: real captures)
    # (nesp_s2l2.data.formats, docs/formats.md).
    format: Literal[("auto", *DETECT_ORDER)] = "auto"
    # Options of that format's reader (docs/formats.md), e.g. {normalize: false}: an IDR-style
    # (pandora, nersp, pisr) or NeISF copy in the world it was exported from, not the format's
    # normalized one; {mask_background: true}: object masks only (pandora, nersp, pisr,
    # angles); {response: linear, angle_sense: down, holdout: "003,007"} (angles).
    # Checked by that format's Options schema: here, or at load time when data.format is auto.
    format_options: dict[str, bool | int | float | str] = {}
    sensor: Literal[PATTERNS] | None = None  # DoFP sensor of raw mosaics (None: the file's)
    # Colour channels to train on (None: the images' own); [mono] gives clean R, G, B Stokes
    # as a mono polarization sensor sees them (their mean).
    channels: Annotated[list[str], Field(min_length=1)] | None = None
    # Spectral datasets: the wavelength bands (nm) to train on (None: all). A band-as-channel
    # model gets these channels; a spectral model (model.spectral) samples (ray, band) pairs
    # from them and can be scored at the others (eval.bands_nm): held-out wavelengths.
    bands_nm: WavelengthsNm | None = None
    # The world the dataset is used in (nesp_s2l2.data.world, docs/formats.md): as_read (the
    # reader's; nothing changes), level (turned about the origin so that the cameras' mean up
    # vector becomes +z; no translation or scale), random:<seed> (turned by the rotation
    # nesp_s2l2.rotations.random_rotations(1, seed, include_identity=False) draws). Cameras,
    # rays and the scene box turn; camera-frame Stokes images stay. Renders of a run read it too.
    world: str = "as_read"

    @model_validator(mode="after")
    def _channels_or_bands(self) -> DataConfig:
        if self.bands_nm is not None and self.channels is not None:
            raise config_problem("bands_nm", "give data.channels or data.bands_nm, not both")
        if self.format != "auto":
            try:
                reader_options(self.format, self.format_options)
            except ValueError as exc:
                raise config_problem("format_options", str(exc)) from None
        try:
            check_world(self.world)
        except ValueError as exc:
            raise config_problem("world", str(exc)) from None
        return self
