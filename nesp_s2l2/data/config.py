"""The dataset section of an experiment config (``data:``): which folder, which splits and
images, which channels or wavelength bands. Each field's comment is the meaning of that YAML
key; :class:`nesp_s2l2.train.config.ExperimentConfig` gathers it with the other sections.
Relative ``root`` / ``generate`` paths are resolved against the current working directory."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DataConfig"]


@dataclass
class DataConfig:
    root: str = "data/singularity"  # dataset folder (transforms*.json + EXRs)
    generate: str | None = None  # nesp-datagen config that creates `root` when it is missing
    train_split: str = "train"  # split the model is fitted to
    eval_split: str = "test"  # split of the final metrics
    # Frame key naming the training images: file_path (Stokes EXRs; raw DoFP mosaics when the
    # files are .png/.tif, as in a real camera's folder) or raw_file_path (the simulated
    # sensor mosaics of a dataset generated with capture.kind: dofp).
    image_key: str = "file_path"
    # Frame key of the other splits' images (None: image_key); file_path scores a simulated
    # capture against its clean Stokes EXRs (in the sensor's colour channels).
    eval_image_key: str | None = None
    # Layout of root: auto (detected), nesp (ours), or another project's: nespof, pandora,
    # nersp, neisf, pisr (nesp_s2l2.data.formats, docs/formats.md).
    format: str = "auto"
    sensor: str | None = None  # DoFP sensor of raw mosaics (None: the file's capture.sensor)
    # Colour channels to train on (None: the images' own); [mono] gives clean R, G, B Stokes
    # as a mono polarization sensor sees them (their mean).
    channels: list[str] | None = None
    # Spectral datasets: the wavelength bands (nm) to train on (None: all). A band-as-channel
    # model gets these channels; a spectral model (model.spectral) samples (ray, band) pairs
    # from them and can be scored at the others (eval.bands_nm): held-out wavelengths.
    bands_nm: list[float] | None = None
