"""nesp_s2l2: frame-free polarimetric radiance fields with the S2L2 representation.

Math core (no model, no Mitsuba): :mod:`nesp_s2l2.frames` (frame fields, Stokes rotation),
:mod:`nesp_s2l2.s2l2` (S2L2 / S2L2Inv), :mod:`nesp_s2l2.stokes` (DoP, AoLP, validity).
Conventions: docs/conventions.md — frames are (..., 3, 3) with columns x, y, z, and z is
the direction of propagation.
"""

__version__ = "0.1.0"
