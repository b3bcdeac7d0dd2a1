"""The model's config sections: the field and head (``model:``) and the ray sampler with its
occupancy grid (``sampler:``). Each field's comment is the meaning of that YAML key; an
experiment YAML gathers them with the training sections (:mod:`nesp_s2l2.train.config`).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ModelConfig", "SamplerConfig"]


@dataclass
class ModelConfig:
    head: str = "s2l2"  # polarimetric head: s2l2, duff, duff_linear, theta_phi
    pos_frequencies: int = 8  # positional-encoding frequencies L of position
    dir_frequencies: int = 4  # positional-encoding frequencies L of direction
    width: int = 64  # trunk hidden width
    depth: int = 4  # trunk hidden layers
    skip: int | None = 2  # trunk layer that sees the encoded position again (None: no skip)
    view_width: int = 64  # hidden width of the view-dependent branch
    density_bias: float = -3.0  # added to the raw density before softplus (start nearly empty)
    background: bool = True  # direction-only field for light from outside the box
    background_width: int = 64
    background_depth: int = 2
    background_frequencies: int = 4
    # Spectral field (NeSpoF): the wavelength is an input, PE of (λ − 550 nm)/100 nm, fed to
    # the view branch and the background field; the head outputs one Stokes quantity per
    # (ray, wavelength). Needs a spectral dataset (one channel per band). False: every band
    # is a colour channel of the head (band-as-channel).
    spectral: bool = False
    spectral_trunk: bool = False  # the wavelength also enters the trunk (density depends on it)
    wavelength_frequencies: int = 4  # PE frequencies L of the normalized wavelength


@dataclass
class SamplerConfig:
    num_samples: int = 96  # stratified bins per ray across the scene box
    warmup_samples: int = 32  # bins per ray until the first occupancy update
    box_padding: float = 0.05  # the dataset's scene box grown by this share of its size
    occupancy: bool = True  # skip samples in empty cells of an occupancy grid
    grid_resolution: int = 48  # occupancy cells per axis
    grid_threshold: float = 0.01  # opacity of one step below which a cell counts as empty
    grid_decay: float = 0.95  # running-density decay per update
    grid_update_every: int = 16  # steps between occupancy updates
    grid_warmup: int = 128  # steps before the first update (all cells occupied until then)
    grid_update_fraction: float = 1.0  # share of cells refreshed per update
    early_stop_eps: float = 0.0  # skip samples the light reaching them is below (0: keep)
    alpha_threshold: float = 0.0  # skip samples of lower opacity (0: keep)
