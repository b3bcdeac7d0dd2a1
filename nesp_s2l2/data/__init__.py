"""Datasets → rays + target Stokes.

- :func:`load_dataset` reads a dataset folder once into a :class:`PolarDataset`: our
  ``transforms.json`` layout or, ``format=``, another project's (PANDORA, NeRSP, PISR, NeISF,
  NeSpoF) or a real capture's images per polarizer angle (``angles``), each by one reader class
  with typed options (:mod:`nesp_s2l2.data.formats`, docs/formats.md);
  :func:`nesp_s2l2.data.prepare.prepare_dataset` is what training reads;
- :func:`view_rays` / :func:`split_rays` turn views into :class:`RayBundle` s with Mitsuba's own
  rays and camera Stokes frames (:mod:`nesp_s2l2.data.rays`).
"""

from nesp_s2l2.data.formats import load_dataset
from nesp_s2l2.data.rays import pixel_directions, split_rays, view_rays
from nesp_s2l2.data.types import SPLITS, STOKES_FRAME, PolarDataset, RayBundle, View

__all__ = [
    "SPLITS",
    "STOKES_FRAME",
    "PolarDataset",
    "RayBundle",
    "View",
    "load_dataset",
    "pixel_directions",
    "split_rays",
    "view_rays",
]
