"""Array plumbing (numpy in → numpy out, dtypes, broadcasting) and every input error.

Each bad input must raise ``ValueError`` whose message STARTS with the offending argument's
name (``"stokes: ..."``) or names every argument involved (batch-shape mismatches).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from nesp_s2l2.frames import camera_frame, duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.s2l2 import S2L2Inv, dop, from_s2l2, interpolate, s2l2_distance, to_s2l2

EYE = np.eye(3)
S = np.array([1.0, 0.5, -0.2, 0.1])
R = np.arange(12, dtype=float)
LEFT_HANDED = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, 1]])  # columns x=ŷ, y=x̂, z=ẑ: det −1
SHEARED = np.array([[1.0, 0.1, 0], [0, 1, 0], [0, 0, 1]])
SCALED = 1.01 * EYE
OTHER_Z = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # x̂, −ẑ, ŷ: z = ŷ


# --- numpy in → numpy out, torch in → torch out ----------------------------------------


def test_numpy_in_numpy_out_for_every_function():
    z = np.array([0.3, -0.4, 0.5])
    outs = {
        "theta_phi_frame": theta_phi_frame(z),
        "duff_frame": duff_frame(z),
        "camera_frame": camera_frame(z, np.array([0.0, 0, 1])),
        "rotate_stokes": rotate_stokes(S, EYE, EYE),
        "to_s2l2": to_s2l2(S, EYE),
        "from_s2l2": from_s2l2(R, EYE),
        "s2l2_distance": s2l2_distance(S, EYE, S, duff_frame(z)),
        "dop": dop(to_s2l2(S, EYE)),
        "interpolate": interpolate(S[None], EYE[None], np.ones(1), EYE),
    }
    for name, out in outs.items():
        assert isinstance(out, np.ndarray), name
        assert out.dtype == np.float64, name


def test_lists_and_integers_become_float64_numpy():
    out = to_s2l2([1, 1, 0, 0], np.eye(3, dtype=int))
    assert isinstance(out, np.ndarray) and out.dtype == np.float64
    np.testing.assert_allclose(out[:2], [1, 1])


def test_float32_numpy_stays_float32_and_torch_stays_torch():
    out = to_s2l2(S.astype(np.float32), EYE.astype(np.float32))
    assert out.dtype == np.float32
    t = to_s2l2(torch.tensor(S, dtype=torch.float32), torch.eye(3))
    assert isinstance(t, torch.Tensor) and t.dtype == torch.float32
    # Mixed precision promotes to the wider type.
    assert (
        to_s2l2(torch.tensor(S, dtype=torch.float32), torch.eye(3, dtype=torch.float64)).dtype
        == torch.float64
    )


def test_arbitrary_leading_batch_dims_broadcast():
    rng = np.random.default_rng(0)
    z = rng.normal(size=(2, 1, 5, 3))
    frames = duff_frame(z)
    s = rng.normal(size=(3, 1, 4))
    r = to_s2l2(s, frames)
    assert r.shape == (2, 3, 5, 12)
    np.testing.assert_allclose(r[1, 2, 4], to_s2l2(s[2, 0], frames[1, 0, 4]))
    assert from_s2l2(r, frames).shape == (2, 3, 5, 4)
    assert s2l2_distance(s, frames, s, frames).shape == (2, 3, 5)
    assert dop(r).shape == (2, 3, 5)
    # interpolate: (N, ..., 4), (N, ..., 3, 3), (N, ...) → (...)
    out = interpolate(
        rng.normal(size=(4, 7, 4)),
        duff_frame(rng.normal(size=(4, 7, 3))),
        np.ones((4, 7)),
        duff_frame(rng.normal(size=(7, 3))),
    )
    assert out.shape == (7, 4)


def test_empty_batches_are_fine():
    assert to_s2l2(np.zeros((0, 4)), np.zeros((0, 3, 3))).shape == (0, 12)
    assert from_s2l2(np.zeros((0, 12)), np.zeros((0, 3, 3))).shape == (0, 4)


# --- error cases ------------------------------------------------------------------------

SHAPE_ERRORS = [
    ("stokes", lambda: to_s2l2(np.zeros(3), EYE)),
    ("frame", lambda: to_s2l2(S, np.zeros((3, 4)))),
    ("frame", lambda: to_s2l2(S, np.zeros(9))),
    ("r", lambda: from_s2l2(np.zeros(11), EYE)),
    ("frame", lambda: from_s2l2(R, np.zeros((2, 3)))),
    ("stokes", lambda: rotate_stokes(np.zeros(5), EYE, EYE)),
    ("frame_from", lambda: rotate_stokes(S, np.zeros((4, 3)), EYE)),
    ("frame_to", lambda: rotate_stokes(S, EYE, np.zeros((3,)))),
    ("z", lambda: theta_phi_frame(np.zeros(2))),
    ("z", lambda: duff_frame(np.zeros((4, 4)))),
    ("d", lambda: camera_frame(np.zeros(2), np.array([0.0, 1, 0]))),
    ("up", lambda: camera_frame(np.array([0.0, 0, 1]), np.zeros(4))),
    ("r", lambda: dop(np.zeros(4))),
    ("stokes", lambda: interpolate(np.zeros((2, 3)), np.stack([EYE, EYE]), np.ones(2), EYE)),
    ("frames", lambda: interpolate(np.zeros((2, 4)), np.zeros((2, 3)), np.ones(2), EYE)),
    (
        "frame_out",
        lambda: interpolate(np.zeros((2, 4)), np.stack([EYE, EYE]), np.ones(2), np.zeros(3)),
    ),
    ("s", lambda: s2l2_distance(np.zeros(3), EYE, S, EYE)),
    ("t", lambda: s2l2_distance(S, EYE, np.zeros(5), EYE)),
    ("frame_t", lambda: s2l2_distance(S, EYE, S, np.zeros((3, 2)))),
]


@pytest.mark.parametrize(
    "name, call", SHAPE_ERRORS, ids=[f"{n}-{i}" for i, (n, _) in enumerate(SHAPE_ERRORS)]
)
def test_wrong_trailing_dims_name_the_argument(name, call):
    with pytest.raises(ValueError, match=rf"^{name}: expected .*shape") as info:
        call()
    assert "(" in str(info.value)  # the expected shape is spelled out


def test_wrong_shapes_raise_even_without_validation():
    with pytest.raises(ValueError, match=r"^stokes:"):
        to_s2l2(np.zeros(3), EYE, validate=False)
    with pytest.raises(ValueError, match=r"^r:"):
        from_s2l2(np.zeros(13), EYE, validate=False)


BATCH_ERRORS = [
    (("stokes", "frame"), lambda: to_s2l2(np.zeros((5, 4)), np.stack([EYE] * 4))),
    (("r", "frame"), lambda: from_s2l2(np.zeros((2, 12)), np.stack([EYE] * 3))),
    (
        ("stokes", "frame_from", "frame_to"),
        lambda: rotate_stokes(np.zeros((2, 4)), np.stack([EYE] * 3), EYE),
    ),
    (("d", "up"), lambda: camera_frame(np.ones((2, 3)), np.ones((3, 3)))),
    (
        ("s", "frame_s", "t", "frame_t"),
        lambda: s2l2_distance(np.zeros((2, 4)), EYE, np.zeros((3, 4)), EYE),
    ),
    (
        ("stokes", "frames", "weights"),
        lambda: interpolate(np.zeros((2, 5, 4)), np.stack([EYE] * 2), np.ones((2, 4)), EYE),
    ),
    (
        ("stokes", "frames", "weights"),
        lambda: interpolate(np.zeros((2, 4)), np.stack([EYE] * 3), np.ones(2), EYE),
    ),
]


@pytest.mark.parametrize("names, call", BATCH_ERRORS, ids=["+".join(n) for n, _ in BATCH_ERRORS])
def test_mismatched_batch_shapes_name_the_arguments(names, call):
    with pytest.raises(ValueError, match="batch shapes do not broadcast") as info:
        call()
    for name in names:
        assert f"{name} batch" in str(info.value)


def test_interpolate_needs_a_leading_axis():
    with pytest.raises(ValueError, match="leading N axis"):
        interpolate(S, EYE[None], np.ones(1), EYE)
    with pytest.raises(ValueError, match=r"^weights:"):
        interpolate(S[None], EYE[None], 1.0, EYE)


NAN = float("nan")
INF = float("inf")
NONFINITE = [
    ("stokes", lambda: to_s2l2(np.array([1.0, NAN, 0, 0]), EYE)),
    ("frame", lambda: to_s2l2(S, np.where(EYE == 1, INF, 0.0))),
    ("r", lambda: from_s2l2(np.full(12, NAN), EYE)),
    ("frame", lambda: from_s2l2(R, np.full((3, 3), NAN))),
    ("stokes", lambda: rotate_stokes(np.array([INF, 0, 0, 0]), EYE, EYE)),
    ("frame_from", lambda: rotate_stokes(S, np.full((3, 3), NAN), EYE)),
    ("z", lambda: theta_phi_frame(np.array([NAN, 0, 1]))),
    ("z", lambda: duff_frame(np.array([0, INF, 1]))),
    ("d", lambda: camera_frame(np.array([NAN, 0, 1]), np.array([0.0, 1, 0]))),
    ("weights", lambda: interpolate(S[None], EYE[None], np.array([NAN]), EYE)),
    ("stokes", lambda: interpolate(np.full((1, 4), NAN), EYE[None], np.ones(1), EYE)),
    ("t", lambda: s2l2_distance(S, EYE, np.full(4, NAN), EYE)),
]


@pytest.mark.parametrize(
    "name, call", NONFINITE, ids=[f"{n}-{i}" for i, (n, _) in enumerate(NONFINITE)]
)
def test_non_finite_values_name_the_argument(name, call):
    with pytest.raises(ValueError, match=rf"^{name}: \d+ non-finite"):
        call()


def test_zero_direction_and_parallel_camera_up():
    with pytest.raises(ValueError, match=r"^z: zero-length"):
        duff_frame(np.zeros(3))
    with pytest.raises(ValueError, match=r"^d: .*parallel"):
        camera_frame(np.array([0.0, 0, 2]), np.array([0.0, 0, -1]))


BAD_FRAMES = {
    "left-handed": (LEFT_HANDED, "right-handed"),
    "sheared": (SHEARED, "orthonormal"),
    "scaled": (SCALED, "orthonormal"),
}


@pytest.mark.parametrize("kind", list(BAD_FRAMES))
def test_bad_frames_name_the_argument(kind):
    frame, what = BAD_FRAMES[kind]
    calls = {
        "frame": [lambda: to_s2l2(S, frame), lambda: from_s2l2(R, frame)],
        "frame_from": [lambda: rotate_stokes(S, frame, EYE)],
        "frame_to": [lambda: rotate_stokes(S, EYE, frame)],
        "frames": [lambda: interpolate(S[None], frame[None], np.ones(1), EYE)],
        "frame_out": [lambda: interpolate(S[None], EYE[None], np.ones(1), frame)],
        "frame_s": [lambda: s2l2_distance(S, frame, S, EYE)],
        "frame_t": [lambda: s2l2_distance(S, EYE, S, frame)],
    }
    for name, fns in calls.items():
        for fn in fns:
            with pytest.raises(ValueError, match=rf"^{name}: frame is not {what}"):
                fn()
    # One bad frame in a batch of good ones is enough.
    batch = np.stack([EYE, EYE, frame])
    with pytest.raises(ValueError, match=rf"^frame: frame is not {what}"):
        to_s2l2(np.zeros((3, 4)), batch)


def test_frame_tolerance_is_documented_and_dtype_dependent():
    """FRAME_TOL: 1e-6 (float64), 1e-4 (float32) on max |FᵀF − I|."""
    slightly = np.eye(3) * (1 + 1e-5)
    with pytest.raises(ValueError, match="orthonormal"):
        to_s2l2(S, slightly)  # float64: 2e-5 > 1e-6
    to_s2l2(S.astype(np.float32), slightly.astype(np.float32))  # float32: 2e-5 < 1e-4
    to_s2l2(S, np.eye(3) * (1 + 1e-7))


def test_rotate_stokes_requires_a_shared_z():
    with pytest.raises(
        ValueError, match=r"^frame_to: frames must share the propagation direction z"
    ):
        rotate_stokes(S, EYE, OTHER_Z)
    # Batched: one mismatching pair is enough.
    z = np.array([[0.0, 0, 1], [0, 1, 1]]) / np.array([[1.0], [math.sqrt(2)]])
    with pytest.raises(ValueError, match="share the propagation direction"):
        rotate_stokes(np.zeros((2, 4)), duff_frame(z), duff_frame(z[::-1]))


def test_validate_false_skips_value_checks_explicitly():
    bad = np.array([1.0, NAN, 0, 0])
    out = to_s2l2(bad, LEFT_HANDED, validate=False)
    assert np.isnan(out[1:11]).all()
    rotate_stokes(S, EYE, OTHER_Z, validate=False)  # no z check either
    layer = S2L2Inv()  # the layer's hot path: validate=False by default ...
    layer(torch.zeros(12), torch.tensor(LEFT_HANDED))
    with pytest.raises(ValueError, match=r"^frame: frame is not right-handed"):
        S2L2Inv(validate=True)(torch.zeros(12), torch.tensor(LEFT_HANDED))  # ... opt in
