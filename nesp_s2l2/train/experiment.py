"""What an experiment config builds over a dataset: the wavelength bands it trains on
(:func:`training_bands`) and its untrained model (:func:`model_of`)."""

from __future__ import annotations

import torch

from nesp_s2l2.data.spectral import band_indices
from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.model import PolarRadianceModel, build_model
from nesp_s2l2.train.config import ExperimentConfig

__all__ = ["model_of", "training_bands"]


def model_of(
    config: ExperimentConfig,
    scene_bbox: torch.Tensor,
    channels: int,
    wavelengths_nm: list[float] | None = None,
) -> PolarRadianceModel:
    """The (untrained) model of an experiment config over a dataset's scene box (a spectral
    model: 1 channel and its training ``wavelengths_nm``), with the loss weights
    ``train.loss_weights`` and the regularizers' ``train.distortion_weight`` and
    ``train.plane_tv_weight``."""
    return build_model(
        config.model,
        config.sampler,
        scene_bbox,
        channels,
        wavelengths_nm,
        loss_weights=config.train.loss_weights,
        distortion_weight=config.train.distortion_weight,
        plane_tv_weight=config.train.plane_tv_weight,
    )


def training_bands(config: ExperimentConfig, dataset: PolarDataset) -> list[float] | None:
    """The wavelengths (nm) a run trains on: ``data.bands_nm`` or all bands of a spectral
    dataset; None for a colour dataset. ValueError (naming the key) when ``model.spectral``
    needs a spectral dataset or a band is not in the dataset."""
    bands = dataset.wavelengths_nm
    if bands is None:
        if config.model.spectral or config.data.bands_nm is not None:
            key = "model.spectral" if config.model.spectral else "data.bands_nm"
            raise ValueError(
                f"{key}: needs a spectral dataset (one channel per wavelength band, named in "
                f"nm); {dataset.root} has channels {dataset.channels}"
            )
        return None
    if config.data.bands_nm is None:
        return list(bands)
    return [bands[i] for i in band_indices(bands, config.data.bands_nm, "data.bands_nm")]
