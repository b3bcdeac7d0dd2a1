"""Grid conventions of the spherical formats (docs/conventions.md, "Frame fields")."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from nesp_s2l2.envmap import (
    PerspectiveCamera,
    cross_to_cube,
    cube_to_cross,
    frame_field,
    grid,
    grid_shape,
    pixel_solid_angles,
)
from nesp_s2l2.envmap.grids import CUBE_FORWARD, CUBE_UP
from nesp_s2l2.frames import camera_frame, theta_phi_frame


def _check_frames(dirs: torch.Tensor, frames: torch.Tensor) -> None:
    eye = torch.eye(3, dtype=frames.dtype)
    assert torch.allclose(frames.transpose(-1, -2) @ frames, eye, atol=1e-12)
    assert bool((torch.linalg.det(frames) > 0).all())
    assert torch.allclose(frames[..., :, 2], -dirs, atol=1e-12)  # z = propagation = -dirs
    assert torch.allclose(dirs.norm(dim=-1), torch.ones(()).double(), atol=1e-12)


def test_equirect_layout() -> None:
    dirs, frames = grid("equirect", 8)
    assert dirs.shape == (8, 16, 3) and frames.shape == (8, 16, 3, 3)
    _check_frames(dirs, frames)
    # Row 0 is nearest +z, the last row nearest -z; z decreases down the rows.
    assert bool((dirs[0, :, 2] > 0.98).all()) and bool((dirs[-1, :, 2] < -0.98).all())
    assert bool((dirs[1:, 0, 2] < dirs[:-1, 0, 2]).all())
    phi = torch.atan2(dirs[3, :, 1], dirs[3, :, 0])
    # Column 0 nearest φ = −π, φ grows with the column.
    assert float(phi[0]) == pytest.approx(-math.pi + math.pi / 16, abs=1e-12)
    assert bool((phi[1:] > phi[:-1]).all())
    assert torch.allclose(frames, theta_phi_frame(-dirs), atol=1e-14)


def test_cubemap_faces_and_cameras() -> None:
    n = 5  # odd: each face has a centre pixel
    dirs, frames = grid("cubemap", n)
    assert dirs.shape == (6, n, n, 3) and frames.shape == (6, n, n, 3, 3)
    _check_frames(dirs, frames)
    expected_forward = [(0, 0, 1), (-1, 0, 0), (0, 1, 0), (1, 0, 0), (0, -1, 0), (0, 0, -1)]
    expected_up = [(0, -1, 0), (0, 0, 1), (0, 0, 1), (0, 0, 1), (0, 0, 1), (0, 1, 0)]
    for f in range(6):
        fwd = torch.tensor(expected_forward[f], dtype=torch.float64)
        up = torch.tensor(expected_up[f], dtype=torch.float64)
        assert torch.allclose(dirs[f, n // 2, n // 2], fwd)
        # Row 0 at the top (towards camera up); columns grow to the right = forward × up.
        assert float((dirs[f, 0, n // 2] - dirs[f, -1, n // 2]) @ up) > 0
        right = torch.linalg.cross(fwd, up, dim=-1)
        assert float((dirs[f, n // 2, -1] - dirs[f, n // 2, 0]) @ right) > 0
        # Frames are the face camera's Mitsuba camera frame.
        assert torch.allclose(frames[f], camera_frame(dirs[f], up.expand(n, n, 3)), atol=1e-14)
    assert torch.equal(CUBE_FORWARD, torch.tensor(expected_forward, dtype=torch.float64))
    assert torch.equal(CUBE_UP, torch.tensor(expected_up, dtype=torch.float64))


def test_cubemap_field_matches_grid_frames() -> None:
    dirs, frames = grid("cubemap", 6)
    assert torch.allclose(frame_field("cubemap", -dirs), frames, atol=1e-14)
    dirs, frames = grid("equirect", 6)
    assert torch.allclose(frame_field("equirect", -dirs), frames, atol=1e-14)


def _angle(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return torch.atan2(torch.linalg.cross(a, b, dim=-1).norm(dim=-1), (a * b).sum(-1))


@pytest.mark.parametrize("n", [3, 6])
def test_cube_faces_meet_at_their_edges(n: int) -> None:
    """Every edge pixel's nearest pixel on another face is at most as far as its in-face
    neighbour one row (column) inwards; the pixels of an edge (corners aside: two faces are
    equally near there) have distinct neighbours along one edge of one face, and each face
    meets exactly the four faces not opposite it."""
    dirs, _ = grid("cubemap", n)
    opposite = {0: 5, 1: 3, 2: 4, 3: 1, 4: 2, 5: 0}
    for f in range(6):
        others = [g for g in range(6) if g != f]
        pool = dirs[others].reshape(-1, 3)
        edges = [  # (edge pixels, their in-face neighbours one step inwards)
            (dirs[f, 0], dirs[f, 1]),
            (dirs[f, -1], dirs[f, -2]),
            (dirs[f, :, 0], dirs[f, :, 1]),
            (dirs[f, :, -1], dirs[f, :, -2]),
        ]
        met = set()
        for edge, inward in edges:
            ang = _angle(edge[:, None, :], pool[None, :, :])  # (n, 5 n²)
            nearest = ang.min(-1)
            assert bool((nearest.values <= _angle(edge, inward) + 1e-12).all()), f
            face, row, col = np.unravel_index(nearest.indices[1:-1].numpy(), (5, n, n))
            assert len(set(face)) == 1 and len(set(zip(row, col, strict=True))) == n - 2
            assert set(row) <= {0, n - 1} or set(col) <= {0, n - 1}  # along one edge of it
            assert len(set(row)) == 1 or len(set(col)) == 1
            met.add(others[int(face[0])])
        assert met == set(range(6)) - {f, opposite[f]}, f


@pytest.mark.parametrize("n", [2, 5])
def test_unfolded_cross_is_continuous(n: int) -> None:
    """Pixels adjacent in the cross image (up above front, down below it, left | front |
    right | back in one row, back wrapping round to left) look along adjacent directions:
    no step between them exceeds the largest in-face step."""
    dirs, _ = grid("cubemap", n)
    pitch = max(
        float(_angle(dirs[:, :, :-1], dirs[:, :, 1:]).max()),
        float(_angle(dirs[:, :-1], dirs[:, 1:]).max()),
    )
    cross = torch.from_numpy(cube_to_cross(dirs.numpy()))  # (3n, 4n, 3), zeros off the faces
    filled = cross.norm(dim=-1) > 0
    steps = []
    for axis in (0, 1):
        m = cross.shape[axis] - 1
        both = filled.narrow(axis, 0, m) & filled.narrow(axis, 1, m)
        steps.append(_angle(cross.narrow(axis, 0, m)[both], cross.narrow(axis, 1, m)[both]))
    steps.append(_angle(cross[n : 2 * n, -1], cross[n : 2 * n, 0]))  # back's right → left
    horizontal = n * (4 * n - 1) + 2 * n * (n - 1)  # the middle row band, up and down
    vertical = n * (3 * n - 1) + 3 * n * (n - 1)  # the middle column band, left/right/back
    assert [len(s) for s in steps] == [vertical, horizontal, n]
    for s in steps:
        assert float(s.max()) <= pitch + 1e-12


@pytest.mark.parametrize("fmt,res", [("equirect", 7), ("cubemap", 5), ("cubemap", 32)])
def test_solid_angles_sum_to_four_pi(fmt: str, res: int) -> None:
    omega = pixel_solid_angles(fmt, res)
    assert omega.shape == grid_shape(fmt, res)
    assert float(omega.sum()) == pytest.approx(4 * math.pi, rel=1e-12)
    assert bool((omega > 0).all())


def test_cube_solid_angles_against_jacobian() -> None:
    # dΩ = dA / (1 + a² + b²)^{3/2} on the face plane, fine midpoint rule per pixel.
    n, sub = 4, 64
    omega = pixel_solid_angles("cubemap", n)[0]
    t = (torch.arange(n * sub, dtype=torch.float64) + 0.5) / (n * sub) * 2 - 1
    a, b = t[None, :], t[:, None]
    dens = (2 / (n * sub)) ** 2 / (1 + a * a + b * b) ** 1.5
    approx = dens.reshape(n, sub, n, sub).sum((1, 3))
    assert torch.allclose(omega, approx, rtol=1e-4)


def test_perspective_camera_grid() -> None:
    cam = PerspectiveCamera(
        forward=(1.0, 1.0, 0.2), up=(0.0, 0.0, 1.0), fov_deg=60, width=8, height=6
    )
    dirs, frames = cam.grid()
    assert dirs.shape == (6, 8, 3)
    _check_frames(dirs, frames)
    # Pixel centres sit at tangents (2(j + ½)/W − 1)·tan(fov/2) to the right and
    # (1 − 2(i + ½)/H)·tan(fov/2)·H/W up (square pixels, fov along the width).
    f = torch.tensor([1.0, 1.0, 0.2], dtype=torch.float64) / math.sqrt(2.04)
    right = torch.tensor([1.0, -1.0, 0.0], dtype=torch.float64) / math.sqrt(2)  # f × ẑ
    up = torch.linalg.cross(right, f, dim=-1)
    along = dirs @ f
    half = math.tan(math.radians(30))
    cols = (2 * (torch.arange(8, dtype=torch.float64) + 0.5) / 8 - 1) * half
    rows = (1 - 2 * (torch.arange(6, dtype=torch.float64) + 0.5) / 6) * half * 6 / 8
    torch.testing.assert_close(dirs @ right / along, cols.expand(6, 8), rtol=0, atol=1e-12)
    torch.testing.assert_close(dirs @ up / along, rows[:, None].expand(6, 8), rtol=0, atol=1e-12)
    torch.testing.assert_close(frames, camera_frame(dirs, up.expand_as(dirs)), rtol=0, atol=1e-12)
    # ... so the outer pixel edges span the 60° field of view.
    edge = math.degrees(2 * math.atan(float(cols[-1]) + half / 8))
    assert edge == pytest.approx(60, abs=1e-9)
    assert float(dirs[0, 0] @ up) > 0 and float(dirs[0, 0] @ right) < 0
    with pytest.raises(ValueError, match="up"):
        PerspectiveCamera(forward=(0.0, 0.0, 1.0), up=(0.0, 0.0, 2.0))
    with pytest.raises(ValueError, match="fov_deg"):
        PerspectiveCamera(forward=(1.0, 0.0, 0.0), fov_deg=180)


def test_grid_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="fmt"):
        grid("fisheye", 4)
    with pytest.raises(ValueError, match="res"):
        grid("equirect", 0)
    with pytest.raises(ValueError, match="frame field"):
        frame_field("nope", torch.ones(2, 3))


def test_cross_round_trip_and_layout() -> None:
    n = 3
    cube = np.arange(6 * n * n * 2, dtype=np.float32).reshape(6, n, n, 2)
    cross = cube_to_cross(cube)
    assert cross.shape == (3 * n, 4 * n, 2)
    np.testing.assert_array_equal(cross_to_cube(cross), cube)
    # Up face in row 0 column 1; left, front, right, back in row 1; down in row 2 column 1.
    np.testing.assert_array_equal(cross[0:n, n : 2 * n], cube[0])
    np.testing.assert_array_equal(cross[n : 2 * n, 3 * n : 4 * n], cube[4])
    np.testing.assert_array_equal(cross[2 * n :, n : 2 * n], cube[5])
    assert not cross[0:n, 0:n].any()
    with pytest.raises(ValueError, match="cross"):
        cross_to_cube(np.zeros((5, 4)))
