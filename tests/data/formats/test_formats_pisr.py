"""PISR's raw layout (github.com/GCChen97/PISR, datasets/pol_dtu.py): round trip through the
12-bit DoFP mosaic, a polarizer seen by rolled cameras recorded the way PISR's camera records
(cells 90°, 45° / 135°, 0°, systems/loss_pol.py calc_aop_dop), PISR's own AoP from the same
mosaic, the distortion against OpenCV, the capture gamma, and the one-line errors."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
import torch

from nesp_s2l2.data import load_dataset, view_rays
from nesp_s2l2.data.formats import detect_format, export_dataset
from nesp_s2l2.data.types import Intrinsics, PolarDataset, View

pytest.importorskip("polanalyser", reason="needs the [dofp] extra (OpenCV)")

SIZE = 24


def _smooth_dataset() -> PolarDataset:
    """Views whose Stokes are affine in (row, col): bilinear demosaicing is exact on them
    away from the border, so the round trip is limited by the 12-bit raw alone."""
    rows, cols = np.meshgrid(np.arange(SIZE), np.arange(SIZE), indexing="ij")
    intr = Intrinsics(30.0, 30.0, 12.0, 12.0, k1=0.04, p1=0.002)
    views = []
    for i, az in enumerate(np.linspace(0, 2 * np.pi, 5, endpoint=False)):
        pos = 2.5 * np.array([np.cos(az), np.sin(az), 0.3])
        back = pos / np.linalg.norm(pos)
        right = np.cross([0.0, 0.0, 1.0], back)
        right /= np.linalg.norm(right)
        c2w = np.eye(4)
        c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, np.cross(back, right), back, pos
        s = np.zeros((SIZE, SIZE, 3, 4), np.float32)
        for c in range(3):
            s[..., c, 0] = 0.5 + 0.02 * rows + 0.01 * cols + 0.1 * c + 0.05 * i
            s[..., c, 1] = 0.1 - 0.004 * rows + 0.002 * cols
            s[..., c, 2] = -0.05 + 0.003 * rows + 0.003 * cols
        views.append(
            View(f"v{i}", torch.from_numpy(c2w), SIZE, SIZE, 1.0, torch.from_numpy(s), intr)
        )
    box = torch.tensor([[-1.0, -1, -1], [1, 1, 1]], dtype=torch.float64)
    return PolarDataset("smooth", ["R", "G", "B"], {"train": views[:4], "test": views[4:]}, box)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    dataset = _smooth_dataset()
    out = tmp_path_factory.mktemp("pisr")
    export_dataset(dataset, "pisr", out)
    return dataset, out


def test_round_trip_through_the_12_bit_mosaic(exported):
    """Rays exactly (K halved and doubled, the same distortion); mono Stokes (mean of R, G, B)
    within 2 raw steps of the set's white level away from the 2-pixel border (measured:
    0.7 steps), s3 unobserved."""
    dataset, out = exported
    assert detect_format(out) == "pisr"
    back = load_dataset(out)
    assert back.channels == ["mono"] and back.meta["gamma"] == 1.0
    import json

    white = json.loads((out / "nesp_export.json").read_text())["stokes_scale"]
    world = torch.tensor(back.meta["world_from_format"])
    for split, views in dataset.splits.items():
        for a, b in zip(views, back.splits[split], strict=True):
            ra, rb = view_rays(a, torch.float64), view_rays(b, torch.float64)
            torch.testing.assert_close(rb.directions, ra.directions, atol=1e-7, rtol=0)
            torch.testing.assert_close(
                rb.origins * world[0, 0] + world[:3, 3], ra.origins, atol=1e-6, rtol=0
            )
            mono = a.stokes.double().mean(dim=2)[2:-2, 2:-2, :3]
            err = (b.stokes[2:-2, 2:-2, 0, :3].double() - mono).abs()
            assert float(err.max()) <= 2 * white / 4095
            assert not b.mask[..., 3].any()


def _write_capture(root, scene, scene_tools, gamma=1.0):
    """PISR's files for ``scene``: the 12-bit mosaic its IMX250MZR records (calc_aop_dop's
    layout), ``camera_matrix`` of the half-size image, IDR cameras, the gamma file."""
    h = w = scene.size
    theta = np.tile(np.array([[90.0, 45.0], [135.0, 0.0]]), (h // 2, w // 2))
    rows, cols = np.indices((h, w))
    intensity = np.zeros((h, w))
    for t in (0.0, 45.0, 90.0, 135.0):
        intensity = np.where(theta == t, scene_tools.intensities(scene.alpha, t), intensity)
    stored = (0.8 * intensity) ** gamma  # the camera applied its gamma; PISR undoes it
    (root / "raw").mkdir()
    np.save(root / "raw" / "000.npy", np.round(stored * 4095).astype(np.uint16))
    K = np.array([[scene.fx / 2, 0, scene.cx / 2], [0, scene.fx / 2, scene.cy / 2], [0, 0, 1]])
    np.savez(root / "intrinsics.npz", camera_matrix=K, dist_coeffs=np.zeros(5))
    np.savez(
        root / "cameras_sphere.npz",
        world_mat_0=scene_tools.world_mat(scene, 0.5),
        scale_mat_0=np.eye(4),
    )
    (root / f"gamma{gamma}.txt").write_text(str(gamma))


def _pisr_aop(raw: np.ndarray) -> np.ndarray:
    """PISR's calc_aop_dop on every 2x2 cell (systems/loss_pol.py)."""
    i90, i45, i135, i0 = raw[0::2, 0::2], raw[0::2, 1::2], raw[1::2, 0::2], raw[1::2, 1::2]
    return 0.5 * np.arctan2(i45 - i135, i0 - i90)


@pytest.mark.parametrize(("roll_deg", "gamma"), [(30.0, 1.0), (-30.0, 1.0), (30.0, 2.0)])
def test_rolled_camera_sees_the_polarizer_axis(tmp_path, scene_tools, roll_deg, gamma):
    scene = scene_tools.camera_scene(roll_deg, size=SIZE)
    _write_capture(tmp_path, scene, scene_tools, gamma)
    view = load_dataset(tmp_path, format="pisr").splits["train"][0]
    s = view.stokes[2:-2, 2:-2, 0].double().numpy()
    aolp = 0.5 * np.arctan2(s[..., 2], s[..., 1])
    alpha = scene.alpha[2:-2, 2:-2]
    assert scene_tools.aolp_difference(aolp, alpha).max() < math.radians(0.5)
    assert abs(aolp.mean() - math.radians(-roll_deg)) < math.radians(0.5)
    np.testing.assert_allclose(s[..., 0], 0.8, atol=2e-3)  # linear again after the gamma
    raw = np.load(tmp_path / "raw" / "000.npy").astype(np.float64)
    theirs = _pisr_aop((raw / 4095) ** (1 / gamma))
    assert abs(theirs.mean() - math.radians(-roll_deg)) < math.radians(0.5)


def test_distortion_matches_opencv_undistort_points(exported):
    """Pixel centres (PISR: +0.5) undistorted by OpenCV with PISR's doubled camera_matrix and
    its dist_coeffs give our rays' directions."""
    cv2 = pytest.importorskip("cv2")
    _, out = exported
    view = load_dataset(out).splits["train"][0]
    intr = np.load(out / "intrinsics.npz")
    K = intr["camera_matrix"].copy()
    K[:2] *= 2
    cols, rows = np.meshgrid(np.arange(SIZE) + 0.5, np.arange(SIZE) + 0.5)
    pts = np.stack([cols, rows], -1).reshape(-1, 1, 2)
    und = cv2.undistortPoints(
        pts,
        K,
        intr["dist_coeffs"],
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12),
    )
    und = und.reshape(SIZE, SIZE, 2)
    d_cam = np.stack([und[..., 0], -und[..., 1], -np.ones((SIZE, SIZE))], -1)  # OpenGL axes
    d_cam /= np.linalg.norm(d_cam, axis=-1, keepdims=True)
    d = d_cam @ view.c2w[:3, :3].double().numpy().T
    ours = view_rays(view, torch.float64).directions.numpy().reshape(SIZE, SIZE, 3)
    np.testing.assert_allclose(ours, d, atol=1e-7)


@pytest.fixture
def folder(tmp_path, exported):
    root = tmp_path / "p"
    shutil.copytree(exported[1], root)
    return root


def test_non_positive_definite_camera_matrix(folder):
    intr = dict(np.load(folder / "intrinsics.npz"))
    intr["camera_matrix"][1, 1] *= -1
    np.savez(folder / "intrinsics.npz", **intr)
    with pytest.raises(ValueError, match=r"intrinsics.npz: camera_matrix: .*not positive definite"):
        load_dataset(folder)


def test_missing_intrinsics_key(folder):
    intr = dict(np.load(folder / "intrinsics.npz"))
    del intr["dist_coeffs"]
    np.savez(folder / "intrinsics.npz", **intr)
    with pytest.raises(ValueError, match=r"intrinsics.npz: missing key 'dist_coeffs'"):
        load_dataset(folder)


def test_view_count_mismatch(folder):
    (folder / "raw" / "003.npy").unlink()
    with pytest.raises(
        ValueError, match=r"view counts do not match .*world_mat_\*: 5, raw/\*.npy: 4"
    ):
        load_dataset(folder)


def test_raw_of_the_wrong_kind(folder):
    np.save(folder / "raw" / "001.npy", np.zeros((SIZE, SIZE - 1), np.uint16))
    with pytest.raises(ValueError, match=r"raw/001.npy: a IMX250MZR mosaic needs"):
        load_dataset(folder)
    np.save(folder / "raw" / "001.npy", np.full((SIZE, SIZE), 5000, np.uint16))
    with pytest.raises(ValueError, match=r"raw/001.npy: PISR raw frames are 12-bit"):
        load_dataset(folder)


def test_missing_gamma_file(folder):
    (folder / "gamma1.0.txt").unlink()
    with pytest.raises(FileNotFoundError, match=r"no gamma<value>.txt"):
        load_dataset(folder)
