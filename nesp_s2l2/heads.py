"""Public home of the polarimetric heads (implementation: :mod:`nesp_s2l2.fields.heads`)."""

from nesp_s2l2.fields.heads import (
    HEAD_NAMES,
    AngleHead,
    LinearFrameHead,
    PolarHead,
    S2L2Head,
    build_head,
    singular_set,
)

__all__ = [
    "HEAD_NAMES",
    "PolarHead",
    "S2L2Head",
    "AngleHead",
    "LinearFrameHead",
    "build_head",
    "singular_set",
]
