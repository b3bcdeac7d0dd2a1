"""The model's config sections: the field and head (``model:``) and the ray sampler with its
occupancy grid (``sampler:``). Each field's comment is the meaning of that YAML key; an
experiment YAML gathers them with the training sections (:mod:`nesp_s2l2.train.config`).

The defaults are the shipped default experiment (``configs/experiments/demo.yaml``: a 2 × 64
trunk without a skip, 64 bins, a 64³ grid; docs/evaluation.md has the evidence), so
``ModelConfig()`` builds the model the documented demo trains (a test holds them equal).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from nesp_s2l2.fields.encodings import ENCODINGS
from nesp_s2l2.fields.heads import HEAD_NAMES
from nesp_s2l2.io.config import Schema, config_problem
from nesp_s2l2.render.samplers import CONTRACTIONS, GRID_REFRESHES

__all__ = ["ModelConfig", "SamplerConfig"]


class ModelConfig(Schema):
    head: Literal[HEAD_NAMES] = "s2l2"  # polarimetric head: s2l2, duff, duff_linear, theta_phi
    # The position's encoding. positional: NeRF's sin/cos of pos_frequencies. planes:
    # multi-resolution factorized planes (K-Planes; fields/encodings.py PlaneEncoding), learned
    # features at plane_lr_scale times the lr (as good as positional on the seam demo; on an
    # unbounded capture only coarse levels with train.plane_tv_weight: docs/real_capture.md)
    encoding: Literal[ENCODINGS] = "positional"
    pos_frequencies: int = Field(6, ge=0)  # positional-encoding frequencies L of position
    plane_resolutions: list[int] = [64, 128, 256, 512]  # planes: nodes per side, per level
    plane_features: int = Field(4, gt=0)  # planes: features per plane and level
    plane_lr_scale: float = Field(4.0, gt=0)  # planes: their lr ÷ the network's (train.lr)
    dir_frequencies: int = Field(4, ge=0)  # positional-encoding frequencies L of direction
    width: int = Field(64, gt=0)  # trunk hidden width
    depth: int = Field(2, gt=0)  # trunk hidden layers
    skip: int | None = Field(None, ge=1)  # trunk layer that sees the encoded position again
    view_width: int = Field(64, gt=0)  # hidden width of the view-dependent branch
    density_bias: float = -3.0  # added to the raw density before softplus (start nearly empty)
    background: bool = True  # direction-only field for light from outside the box
    background_width: int = Field(64, gt=0)
    background_depth: int = Field(2, ge=0)
    background_frequencies: int = Field(4, ge=0)
    # Spectral field (NeSpoF): the wavelength is an input, PE of (λ − 550 nm)/100 nm, fed to
    # the view branch and the background field; the head outputs one Stokes quantity per
    # (ray, wavelength). Needs a spectral dataset (one channel per band). False: every band
    # is a colour channel of the head (band-as-channel).
    spectral: bool = False
    spectral_trunk: bool = False  # the wavelength also enters the trunk (density depends on it)
    wavelength_frequencies: int = Field(4, ge=0)  # PE frequencies L of the normalized wavelength

    @model_validator(mode="after")
    def _consistent(self) -> ModelConfig:
        if self.skip is not None and self.skip >= self.depth:
            why = f"must be in 1 .. depth-1 = {self.depth - 1}, got {self.skip}"
            raise config_problem("skip", why)
        if self.spectral_trunk and not self.spectral:
            raise config_problem("spectral_trunk", "needs model.spectral: true")
        if not self.plane_resolutions or min(self.plane_resolutions) < 2:
            why = f"needs one or more resolutions, each >= 2, got {self.plane_resolutions}"
            raise config_problem("plane_resolutions", why)
        return self


class SamplerConfig(Schema):
    # The scene's extent. none: bounded, only the scene box is sampled and the direction-only
    # background is all that lies outside it. inf / l2: unbounded, whole rays are sampled to
    # `far` and the field sees positions through mip-NeRF 360's scene contraction (identity
    # in the box; the rest of space into [-2, 2]^3 with the L-inf norm, the grid's cube, or
    # the ball of radius 2 with the L2 norm, which bends the box's corners too); the
    # background is what is left at `far`. docs/radiance_field.md, "Unbounded scenes"
    contraction: Literal[CONTRACTIONS] = "none"
    num_samples: int = Field(64, gt=0)  # stratified bins per ray across the scene box
    # Unbounded: bins per ray outside the box, half in front of and half behind it, linear in
    # disparity (a ray through the box gets at most num_samples + outer_samples)
    outer_samples: int = Field(64, gt=0)
    far: float = Field(1000.0, gt=1)  # unbounded: where rays end, in box lengths (longest side)
    # Unbounded: no samples closer than this to a ray's origin (world units; 0: from the
    # camera on). Nothing lies that close to a camera in an object capture; the space just in
    # front of the cameras, which few views see, then cannot hold floaters
    near: float = Field(0.0, ge=0)
    warmup_samples: int = Field(32, gt=0)  # bins per ray until the first occupancy update
    box_padding: float = 0.02  # the dataset's scene box grown by this share of its size
    occupancy: bool = True  # skip samples in empty cells of an occupancy grid
    grid_resolution: int = Field(64, gt=0)  # occupancy cells per axis
    grid_threshold: float = 0.01  # opacity of one step below which a cell counts as empty
    grid_decay: float = 0.3  # running-density decay per update
    grid_update_every: int = Field(16, gt=0)  # steps between occupancy updates
    grid_warmup: int = Field(32, ge=0)  # steps before the first update (all cells occupied)
    grid_update_fraction: float = Field(0.25, gt=0, le=1)  # share of cells refreshed per update
    # Which cells an update re-estimates. random: grid_update_fraction of them at random,
    # against grid_threshold. nerfacc: as many random cells plus as many occupied ones, against
    # min(the mean opacity of the cells, grid_threshold) (nerfacc's OccGridEstimator)
    grid_refresh: Literal[GRID_REFRESHES] = "random"
    early_stop_eps: float = Field(0.0, ge=0)  # skip samples the light reaching them is below
    alpha_threshold: float = Field(0.0, ge=0)  # skip samples of lower opacity (0: keep)

    @model_validator(mode="after")
    def _near_needs_unbounded(self) -> SamplerConfig:
        if self.near > 0 and self.contraction == "none":
            why = (
                f"{self.near} needs an unbounded scene (sampler.contraction: inf or l2); a "
                "bounded one samples the scene box only"
            )
            raise config_problem("near", why)
        return self
