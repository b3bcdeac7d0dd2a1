"""The assembled polarimetric radiance field (sampler → field → compositing → head) with its
loss and occupancy-grid schedule; see :mod:`nesp_s2l2.model.pipeline`."""

from nesp_s2l2.model.callbacks import TrainingCallback, TrainingCallbackLocation
from nesp_s2l2.model.config import ModelConfig, SamplerConfig
from nesp_s2l2.model.optim import adam
from nesp_s2l2.model.pipeline import PolarRadianceModel, build_model, padded_box, stokes_loss

__all__ = [
    "ModelConfig",
    "SamplerConfig",
    "TrainingCallback",
    "TrainingCallbackLocation",
    "PolarRadianceModel",
    "adam",
    "build_model",
    "padded_box",
    "stokes_loss",
]
