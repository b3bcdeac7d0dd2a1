"""Datasets → rays + target Stokes.

- :func:`load_dataset` reads our ``transforms.json`` layout and NeSpoF's per-split layout
  into a :class:`PolarDataset` (:mod:`nesp_s2l2.data.loaders`); :func:`load_training_dataset`
  what training reads (the training split from one image key, e.g. raw DoFP mosaics, the
  others from another, e.g. their clean Stokes); ``format=`` reads other projects' layouts
  too (PANDORA, NeRSP, PISR, NeISF, NeSpoF: :mod:`nesp_s2l2.data.formats`, docs/formats.md);
- :func:`view_rays` / :func:`split_rays` turn views into :class:`RayBundle` s with Mitsuba's own
  rays and camera Stokes frames (:mod:`nesp_s2l2.data.rays`).
"""

from nesp_s2l2.data.loaders import SPLITS, STOKES_FRAME, load_dataset
from nesp_s2l2.data.rays import pixel_directions, split_rays, view_rays
from nesp_s2l2.data.training_set import load_training_dataset
from nesp_s2l2.data.types import PolarDataset, RayBundle, View

__all__ = [
    "SPLITS",
    "STOKES_FRAME",
    "PolarDataset",
    "RayBundle",
    "View",
    "load_dataset",
    "load_training_dataset",
    "pixel_directions",
    "split_rays",
    "view_rays",
]
