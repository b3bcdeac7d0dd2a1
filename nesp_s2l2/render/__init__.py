"""Ray sampling and volume rendering as small functions on plain tensors (nerfacc-style).

- :mod:`nesp_s2l2.render.samplers` — ray/box intersection, stratified samples, an occupancy
  grid that skips empty space; samples come out *packed* (``(M, …)`` with ``ray_indices``).
- :mod:`nesp_s2l2.render.volume` — transmittance, weights and compositing of packed samples,
  and the distortion loss of their weights.
"""

from nesp_s2l2.render.samplers import OccupancyGrid, RaySamples, ray_aabb, sample_rays
from nesp_s2l2.render.volume import (
    accumulate,
    distortion,
    render_weights,
    render_weights_dense,
    transmittance_before,
)

__all__ = [
    "OccupancyGrid",
    "RaySamples",
    "ray_aabb",
    "sample_rays",
    "render_weights",
    "render_weights_dense",
    "transmittance_before",
    "accumulate",
    "distortion",
]
