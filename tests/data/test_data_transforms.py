"""nerfstudio / instant-ngp / COLMAP camera files: intrinsics, OpenCV distortion, axes, masks.

Oracles: OpenCV's own ``projectPoints`` for the distortion model and the whole pixel → ray
chain (when OpenCV is installed), the analytic pinhole for the rest; Mitsuba's frame on our
own datasets is checked in tests/data_gen/test_datagen_rays_vs_mitsuba.py.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from nesp_s2l2.data import load_dataset, split_rays, view_rays
from nesp_s2l2.data.rays import (
    distort_normalized,
    opencv_to_opengl,
    pixel_directions,
    undistort_normalized,
)
from nesp_s2l2.data.types import Intrinsics, View
from nesp_s2l2.io.exr import write_stokes_exr
from nesp_s2l2.io.raw import write_raw_png
from tests.core.core_helpers import random_rotations

COEFFS = (-0.21, 0.05, 0.004, 0.0013, -0.0021)  # k1, k2, k3, p1, p2: a real-lens magnitude


def _pose(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    c2w = np.eye(4)
    c2w[:3, :3], c2w[:3, 3] = random_rotations(rng, 1)[0], rng.normal(size=3)
    return c2w


def test_distortion_is_opencvs():
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(0)
    pts = np.concatenate([rng.uniform(-0.6, 0.6, (50, 2)), np.ones((50, 1))], axis=1)
    k1, k2, k3, p1, p2 = COEFFS
    proj, _ = cv2.projectPoints(
        pts, np.zeros(3), np.zeros(3), np.eye(3), np.array([k1, k2, p1, p2, k3])
    )
    xd, yd = distort_normalized(torch.tensor(pts[:, 0]), torch.tensor(pts[:, 1]), COEFFS)
    np.testing.assert_allclose(np.stack([xd, yd], -1), proj[:, 0], atol=1e-12)


def test_undistort_inverts_distort():
    x, y = torch.meshgrid(
        torch.linspace(-0.7, 0.7, 41, dtype=torch.float64),
        torch.linspace(-0.5, 0.5, 31, dtype=torch.float64),
        indexing="ij",
    )
    xd, yd = distort_normalized(x, y, COEFFS)
    ux, uy = undistort_normalized(xd, yd, COEFFS)
    assert float((ux - x).abs().max()) < 1e-12 and float((uy - y).abs().max()) < 1e-12
    # beyond the fold of a strong barrel distortion there is no inverse
    with pytest.raises(ValueError, match="not invertible"):
        undistort_normalized(torch.tensor([2.0]), torch.tensor([0.0]), (-0.5, 0, 0, 0, 0))


def test_rays_project_back_to_pixel_centres():
    """Pixel (row, col)'s ray, projected by OpenCV with the same K and distortion (OpenCV
    camera axes, y down), lands on the COLMAP pixel centre (col + 0.5, row + 0.5)."""
    cv2 = pytest.importorskip("cv2")
    w, h = 12, 8
    intr = Intrinsics(9.5, 10.5, 6.3, 3.7, *COEFFS)
    c2w = torch.tensor(_pose(1))
    d = pixel_directions(c2w, w, h, 1.0, intr).reshape(-1, 3).numpy()
    c2w_cv = opencv_to_opengl(c2w).numpy()  # its own inverse: OpenGL -> OpenCV
    d_cam = d @ c2w_cv[:3, :3]  # world -> OpenCV camera axes
    assert (d_cam[:, 2] > 0).all()  # in front of the camera (OpenCV looks along +z)
    k = np.array([[intr.fl_x, 0, intr.cx], [0, intr.fl_y, intr.cy], [0, 0, 1]])
    k1, k2, k3, p1, p2 = COEFFS
    uv, _ = cv2.projectPoints(d_cam, np.zeros(3), np.zeros(3), k, np.array([k1, k2, p1, p2, k3]))
    rows, cols = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    expected = np.stack([cols.ravel() + 0.5, rows.ravel() + 0.5], -1)
    np.testing.assert_allclose(uv[:, 0], expected, atol=1e-9)


def test_pinhole_intrinsics_analytic():
    c2w = torch.eye(4, dtype=torch.float64)
    # principal point on pixel (row 2, col 5)'s centre: that ray is the optical axis -z
    intr = Intrinsics(8.0, 16.0, 5.5, 2.5)
    d = pixel_directions(c2w, 10, 6, 1.0, intr)
    torch.testing.assert_close(d[2, 5], torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64))
    # one pixel right: x = 1/8; one pixel down: y = -1/16 (image rows go down, camera y up)
    right, below = d[2, 6], d[3, 5]
    assert math.isclose(float(right[0] / -right[2]), 1 / 8, rel_tol=1e-12)
    assert math.isclose(float(below[1] / -below[2]), -1 / 16, rel_tol=1e-12)
    # centred square pixels = the field-of-view camera exactly
    fov = 0.9
    torch.testing.assert_close(
        pixel_directions(c2w, 10, 6, fov, Intrinsics.from_fov(10, 6, fov)),
        pixel_directions(c2w, 10, 6, fov),
        rtol=0,
        atol=1e-15,
    )


def _exr(root, name, h=4, w=6):
    write_stokes_exr(root / f"{name}.exr", np.ones((h, w, 3, 4), np.float32))


def _write(root, doc):
    (root / "transforms.json").write_text(json.dumps(doc))


def test_fl_and_camera_angle_x_files_agree_and_frames_override(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    for root in (tmp_path / "a", tmp_path / "b"):
        _exr(root, "v0")
        _exr(root, "v1")
    pose = _pose(2).tolist()
    fov = 0.8
    focal = 3.0 / math.tan(0.4)
    frames = [
        {"file_path": "v0", "transform_matrix": pose},
        {"file_path": "v1.exr", "transform_matrix": pose, "fl_x": 2 * focal, "cx": 2.0},
    ]
    _write(tmp_path / "a", {"camera_angle_x": fov, "frames": frames})
    _write(
        tmp_path / "b",
        {
            "fl_x": focal,
            "fl_y": focal,
            "cx": 3.0,
            "cy": 2.0,
            "w": 6,
            "h": 4,
            "camera_model": "PINHOLE",
            "frames": frames,
        },
    )
    a, b = (load_dataset(tmp_path / n).splits["train"] for n in "ab")
    for va, vb in zip(a[:1], b[:1], strict=True):
        ra, rb = view_rays(va, torch.float64), view_rays(vb, torch.float64)
        torch.testing.assert_close(ra.directions, rb.directions, rtol=0, atol=1e-12)
        torch.testing.assert_close(ra.camera_frames, rb.camera_frames, rtol=0, atol=1e-12)
        assert math.isclose(va.fov_x, fov, rel_tol=1e-12) and math.isclose(vb.fov_x, fov)
    # the frame's own fl_x and cx win over the file's (fl_y: the file's value in b)
    assert b[1].intrinsics == Intrinsics(2 * focal, focal, 2.0, 2.0)
    assert a[1].intrinsics == Intrinsics(2 * focal, 2 * focal, 2.0, 2.0)


def test_opencv_axes_give_the_same_camera(tmp_path):
    _exr(tmp_path, "v0")
    gl = _pose(3)
    cv = opencv_to_opengl(torch.tensor(gl)).numpy()  # GL -> CV is the same flip
    np.testing.assert_allclose(cv[:3, 2], -gl[:3, 2])  # OpenCV z looks forward
    doc = {"camera_angle_x": 0.7, "frames": [{"file_path": "v0", "transform_matrix": gl.tolist()}]}
    _write(tmp_path, doc)
    ref = view_rays(load_dataset(tmp_path).splits["train"][0], torch.float64)
    doc["camera_convention"] = "opencv"
    doc["frames"][0]["transform_matrix"] = cv.tolist()
    _write(tmp_path, doc)
    view = load_dataset(tmp_path).splits["train"][0]
    torch.testing.assert_close(view.c2w, torch.tensor(gl), rtol=0, atol=1e-15)
    got = view_rays(view, torch.float64)
    torch.testing.assert_close(got.camera_frames, ref.camera_frames, rtol=0, atol=1e-15)


def test_nerfstudio_folder_of_raw_mosaics(tmp_path):
    """A nerfstudio transforms.json (OPENCV model, per-frame w/h, mask_path, no splits) over
    raw IMX250MZR mosaics: mono Stokes with the DoFP mask (s3 never, saturated pixels not,
    the mask_path's zeros not)."""
    pytest.importorskip("polanalyser", reason="needs the [dofp] extra (OpenCV)")
    import imageio.v3 as iio

    (tmp_path / "images").mkdir()
    frames = []
    for i in range(2):
        values = np.full((8, 10), 1200 + 100 * i, np.uint16)
        values[5, 7] = 4095  # saturated
        write_raw_png(tmp_path / "images" / f"frame_{i:05d}.png", values, bits=12)
        frames.append(
            {"file_path": f"images/frame_{i:05d}.png", "transform_matrix": _pose(i).tolist()}
        )
    keep = np.full((8, 10), 255, np.uint8)
    keep[0, 0] = 0
    iio.imwrite(tmp_path / "images" / "mask_00000.png", keep)
    frames[0]["mask_path"] = "images/mask_00000.png"
    frames[1].update({"fl_x": 11.0, "k1": 0.0})
    doc = {
        "camera_model": "OPENCV",
        "fl_x": 9.0,
        "fl_y": 9.5,
        "cx": 5.1,
        "cy": 3.9,
        "w": 10,
        "h": 8,
        "k1": -0.05,
        "k2": 0.01,
        "p1": 0.001,
        "p2": 0.0,
        "capture": {"kind": "dofp", "sensor": "IMX250MZR", "white_level": 4095 * 16},
        "frames": frames,
    }
    _write(tmp_path, doc)
    ds = load_dataset(tmp_path)
    assert ds.channels == ["mono"] and list(ds.splits) == ["train"]
    v0, v1 = ds.splits["train"]
    assert v0.stokes.shape == v0.mask.shape == (8, 10, 1, 4) and v0.mask.dtype == torch.bool
    torch.testing.assert_close(v0.stokes[1, 1, 0, 0], torch.tensor(2 * 1200 / 4095))
    assert not v0.mask[..., 3].any()
    assert not v0.mask[0, 0, 0, :3].any() and v1.mask[0, 0, 0, :3].all()  # mask_path
    assert not v0.mask[4:7, 6:9, 0, :3].any() and int((~v1.mask[..., 0, 0]).sum()) == 9
    assert v0.intrinsics == Intrinsics(9.0, 9.5, 5.1, 3.9, -0.05, 0.01, 0.0, 0.001, 0.0)
    assert v1.intrinsics.fl_x == 11.0 and v1.intrinsics.k1 == 0.0 and v1.intrinsics.k2 == 0.01
    rays = split_rays(ds, "train")
    assert rays.mask.shape == (160, 1, 4)
    assert bool((rays.index(torch.tensor([0])).mask[0, 0] == v0.mask[0, 0, 0]).all())


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"camera_model": "OPENCV_FISHEYE"}, r"unknown camera_model 'OPENCV_FISHEYE'"),
        (
            {"camera_model": "PINHOLE", "k1": 0.1},
            r"camera_model PINHOLE has no distortion.*\['k1'\]",
        ),
        ({"camera_convention": "blender"}, r"unknown camera_convention 'blender'"),
        ({"camera_angle_x": None}, r"intrinsics missing"),
        ({"w": 6}, r"give both 'w' and 'h'"),
        ({"fl_x": -2.0, "camera_angle_x": None}, r"focal lengths must be > 0"),
    ],
)
def test_camera_file_errors_name_file_and_frame(tmp_path, change, message):
    _exr(tmp_path, "v0")
    _exr(tmp_path, "v1")
    doc = {
        "camera_angle_x": 0.7,
        "frames": [
            {"file_path": "v0", "transform_matrix": np.eye(4).tolist(), "fl_x": 5.0},
            {"file_path": "v1", "transform_matrix": np.eye(4).tolist()},
        ],
    }
    for key, value in change.items():
        if value is None:
            doc.pop(key)
        elif key == "fl_x":
            doc["frames"][0]["fl_x"] = value
        else:
            doc[key] = value
    _write(tmp_path, doc)
    frame = "v1" if "intrinsics" in message else "v0"
    with pytest.raises(ValueError, match=rf"transforms\.json: frame '{frame}': " + message):
        load_dataset(tmp_path)


@pytest.mark.parametrize(
    ("pose", "message"),
    [
        ("nan", r"non-finite entry \(nan at row 0, column 3\)"),
        ("scaled", r"rotation is not orthonormal \(max \|RᵀR − I\| = 0\.21"),
    ],
)
def test_a_bad_camera_pose_is_one_line_naming_file_and_frame(tmp_path, capsys, pose, message):
    """A NaN or a scaled rotation in one frame's transform_matrix stops the load at once,
    naming the file and the frame (it once became an IndexError deep in the sampler)."""
    _exr(tmp_path, "v0")
    _exr(tmp_path, "v1")
    bad = np.eye(4)
    if pose == "nan":
        bad[0, 3] = float("nan")
    else:
        bad[:3, :3] *= 1.1
    doc = {
        "camera_angle_x": 0.7,
        "frames": [
            {"file_path": "v0", "transform_matrix": np.eye(4).tolist()},
            {"file_path": "v1", "transform_matrix": bad.tolist()},
        ],
    }
    _write(tmp_path, doc)
    with pytest.raises(ValueError, match=r"transforms\.json: frame 'v1': transform_matrix") as err:
        load_dataset(tmp_path)
    assert "\n" not in str(err.value)
    import re

    assert re.search(message, str(err.value)), str(err.value)


def test_mask_and_mosaic_errors_name_the_file(tmp_path):
    import imageio.v3 as iio

    _exr(tmp_path, "v0")
    np.save(tmp_path / "m.npy", np.ones((4, 6, 3, 3), bool))
    iio.imwrite(tmp_path / "m.png", np.ones((5, 6), np.uint8))
    doc = {
        "camera_angle_x": 0.7,
        "frames": [
            {"file_path": "v0", "transform_matrix": np.eye(4).tolist(), "mask_path": "m.npy"}
        ],
    }
    _write(tmp_path, doc)
    with pytest.raises(ValueError, match=r"m\.npy: a \.npy mask must be bool shaped like"):
        load_dataset(tmp_path)
    doc["frames"][0]["mask_path"] = "m.png"
    _write(tmp_path, doc)
    with pytest.raises(ValueError, match=r"m\.png: mask is 6x5 pixels, its image 6x4"):
        load_dataset(tmp_path)
    np.save(tmp_path / "ok.npy", np.zeros((4, 6, 3, 4), bool))
    doc["frames"][0]["mask_path"] = "ok.npy"
    _write(tmp_path, doc)
    assert not load_dataset(tmp_path).splits["train"][0].mask.any()
    write_raw_png(tmp_path / "odd.png", np.zeros((6, 7), np.uint16), bits=12)
    doc["frames"][0] = {"file_path": "odd.png", "transform_matrix": np.eye(4).tolist()}
    _write(tmp_path, doc)
    with pytest.raises(ValueError, match="raw mosaic but the sensor is unknown"):
        load_dataset(tmp_path)
    with pytest.raises(ValueError, match=r"odd\.png: a IMX250MZR mosaic needs .* got 7x6"):
        load_dataset(tmp_path, raw_pattern="IMX250MZR")


def test_view_mask_must_match_its_image():
    image = torch.zeros(4, 6, 3, 4)
    View("v", torch.eye(4), 6, 4, 0.7, image, mask=torch.ones(4, 6, 3, 4, dtype=torch.bool))
    with pytest.raises(ValueError, match=r"view 'v': mask must be a bool tensor shaped like"):
        View("v", torch.eye(4), 6, 4, 0.7, image, mask=torch.ones(4, 6, 1, 4, dtype=torch.bool))
    with pytest.raises(ValueError, match="bool"):
        View("v", torch.eye(4), 6, 4, 0.7, image, mask=torch.ones(4, 6, 3, 4))
    with pytest.raises(ValueError, match="mask"):
        View("v", torch.eye(4), 6, 4, 0.7, None, mask=torch.ones(4, 5, 3, 4, dtype=torch.bool))
