"""Shared strategies and oracles for the math-core tests (tests/core).

Imported by its full name, ``from tests.core.core_helpers import ...``. Everything here is an
independent re-statement of docs/conventions.md in numpy — the tests compare the library against
it, never against itself.
"""

from __future__ import annotations

import importlib
import math
import os
from types import ModuleType

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

# Modest example counts: the whole tests/core suite must stay well under a minute on 2 cores.
PROPERTY = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FEW = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])

SQRT_HALF = math.sqrt(0.5)


def import_oracle(name: str) -> ModuleType:
    """Import a test-only oracle package (``spherical``, ``quaternionic``: the only checks that
    catch a swapped or conjugated coefficient convention). Missing, it skips the calling test
    module locally, but under CI (``CI`` set, as tests/conftest.py reads it) it is an error:
    those checks must never vanish silently."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        if os.environ.get("CI"):
            raise ImportError(
                f"the oracle package {name!r} is missing; under CI it is required "
                "(pip install -e '.[test]')"
            ) from exc
        pytest.skip(f"oracle package {name!r} not installed", allow_module_level=True)


#: Directions where frame fields are singular or special: the θφ poles (exactly and 1e-9
#: away), the Duff plane z = 0 at several azimuths, and the Duff check vector.
SPECIAL_DIRECTIONS = [
    (0.0, 0.0, 1.0),
    (0.0, 0.0, -1.0),
    (1e-9, 0.0, 1.0),
    (0.0, -1e-9, -1.0),
    (1.0, 0.0, 0.0),
    (0.0, 1.0, 0.0),
    (SQRT_HALF, SQRT_HALF, 0.0),
    (SQRT_HALF, -SQRT_HALF, 0.0),
    (SQRT_HALF, 0.0, SQRT_HALF),
    (0.6, 0.8, 1e-12),
    (0.6, 0.8, -1e-12),
]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a (w, x, y, z) quaternion (normalized here)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rz(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def frame_with_z(z, psi: float = 0.0) -> np.ndarray:
    """A right-handed orthonormal frame with third column ``z`` (any z, poles included),
    built by Gram–Schmidt from a helper axis, then turned by ``psi`` about z."""
    z = unit(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = unit(helper - (helper @ z) * z)
    y = np.cross(z, x)
    return np.stack((x, y, z), axis=-1) @ rz(psi)


def m_vector(frame: np.ndarray) -> np.ndarray:
    """m = (x + i y)/√2 of a frame (columns x, y, z)."""
    return (frame[..., :, 0] + 1j * frame[..., :, 1]) / math.sqrt(2)


def rotate_rule(stokes: np.ndarray, psi: float) -> np.ndarray:
    """docs/conventions.md: Stokes in G = F·Rz(ψ) from Stokes in F."""
    s0, s1, s2, s3 = stokes
    c, s = math.cos(2 * psi), math.sin(2 * psi)
    return np.array([s0, c * s1 + s * s2, -s * s1 + c * s2, s3])


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """``(n, 3, 3)`` Haar-random rotations."""
    return np.stack([quat_to_matrix(q) for q in rng.normal(size=(n, 4))])


# --- hypothesis strategies -------------------------------------------------------------

angles = st.floats(-math.pi, math.pi, allow_nan=False)
quaternions = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(
    lambda q: sum(v * v for v in q) > 0.05
)
rotations = quaternions.map(quat_to_matrix)
directions = st.one_of(
    st.sampled_from(SPECIAL_DIRECTIONS).map(unit), rotations.map(lambda r: r[:, 2].copy())
)
#: Frames: random rotations, and frames at the special directions with a random turn.
frames = st.one_of(rotations, st.builds(frame_with_z, st.sampled_from(SPECIAL_DIRECTIONS), angles))
components = st.floats(-5, 5, allow_nan=False, allow_infinity=False)
stokes_vectors = st.tuples(*[components] * 4).map(lambda t: np.array(t, dtype=np.float64))
seeds = st.integers(0, 2**32 - 1)


def euler_xyz_deg(rot: np.ndarray) -> list[float]:
    """Angles (a, b, c) in degrees with rot = Rz(c) Ry(b) Rx(a) (a config's ``euler_xyz_deg``)."""
    b = -math.asin(rot[2, 0])
    a = math.atan2(rot[2, 1], rot[2, 2])
    c = math.atan2(rot[1, 0], rot[0, 0])
    return [math.degrees(v) for v in (a, b, c)]
