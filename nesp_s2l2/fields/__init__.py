"""Neural fields: positional encodings, the NeRF trunk, and the polarimetric output heads.

- :mod:`nesp_s2l2.fields.encodings` — sin/cos positional encoding.
- :mod:`nesp_s2l2.fields.mlp` — :class:`RadianceField` (trunk with a skip, density, view
  branch) and :class:`BackgroundField` (direction only).
- :mod:`nesp_s2l2.fields.heads` — ``s2l2``, ``duff``, ``duff_linear``, ``theta_phi`` heads
  (built by :func:`nesp_s2l2.fields.heads.build_head`).
"""

from nesp_s2l2.fields.encodings import PositionalEncoding
from nesp_s2l2.fields.heads import HEAD_NAMES, PolarHead, build_head
from nesp_s2l2.fields.mlp import BackgroundField, RadianceField

__all__ = [
    "PositionalEncoding",
    "RadianceField",
    "BackgroundField",
    "PolarHead",
    "HEAD_NAMES",
    "build_head",
]
