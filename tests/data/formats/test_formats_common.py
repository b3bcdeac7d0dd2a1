"""Format-neutral plumbing of nesp_s2l2.data.formats: the IDR projection decomposition against
OpenCV's (what IDR, PANDORA, NeRSP and PISR call), OpenCV K checks, the RGBE codec against
OpenCV's, the 16-bit PNG writer, and the format registry's errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nesp_s2l2.data import load_dataset
from nesp_s2l2.data.formats import FORMATS, check_format, detect_format
from nesp_s2l2.data.formats.common import decompose_projection, intrinsics_from_K, write_png16
from nesp_s2l2.data.formats.radiance_hdr import hdr_size, read_hdr, write_hdr
from tests.core.core_helpers import random_rotations

cv2 = pytest.importorskip("cv2", reason="needs the [dofp] extra (OpenCV)")


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_decompose_projection_matches_idr_load_K_Rt_from_P(sign):
    """IDR's load_K_Rt_from_P (cv2.decomposeProjectionMatrix; pose = [R^T | centre]) and ours
    agree, for P and −P (the same camera)."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        K = np.array(
            [
                [rng.uniform(50, 900), 0.0, rng.uniform(10, 300)],
                [0.0, rng.uniform(50, 900), rng.uniform(10, 300)],
                [0, 0, 1.0],
            ]
        )
        R = random_rotations(rng, 1)[0]
        centre = rng.normal(size=3) * 3
        P = sign * 0.37 * K @ np.hstack([R, -R @ centre[:, None]])
        out = cv2.decomposeProjectionMatrix(sign * P)  # IDR works on the positive-scale P
        K_cv = out[0] / out[0][2, 2]
        pose_cv = np.eye(4)
        pose_cv[:3, :3] = out[1].T
        pose_cv[:3, 3] = (out[2][:3] / out[2][3])[:, 0]
        K_ours, pose = decompose_projection(P, "test")
        np.testing.assert_allclose(K_ours, K_cv, atol=1e-8 * K.max())
        np.testing.assert_allclose(pose, pose_cv, atol=1e-9)
        np.testing.assert_allclose(pose[:3, :3], R.T, atol=1e-9)


def test_singular_projection_is_a_one_line_error():
    with pytest.raises(ValueError, match=r"^cams.npz: world_mat_0: projection matrix is singular"):
        decompose_projection(np.zeros((3, 4)), "cams.npz: world_mat_0")


@pytest.mark.parametrize(
    "K",
    [
        [[500, 0, 32], [0, -500, 32], [0, 0, 1]],  # fy < 0
        [[0, 0, 32], [0, 500, 32], [0, 0, 1]],  # fx = 0
        [[500, 0, 32], [0, 500, 32], [0.1, 0, 1]],  # not upper triangular
    ],
)
def test_non_positive_definite_K_is_refused(K):
    with pytest.raises(ValueError, match=r"^intr.npz: camera_matrix: .*not positive definite") as e:
        intrinsics_from_K(np.array(K, float), "intr.npz: camera_matrix")
    assert "\n" not in str(e.value)


def test_K_keeps_cx_and_reads_opencv_distortion_order():
    intr = intrinsics_from_K(
        np.array([[400, 0, 31.5], [0, 410, 30], [0, 0, 1.0]]), "k", [0.1, -0.02, 0.003, 0.004, 0.05]
    )
    assert (intr.fl_x, intr.fl_y, intr.cx, intr.cy) == (400, 410, 31.5, 30)
    assert (intr.k1, intr.k2, intr.p1, intr.p2, intr.k3) == (0.1, -0.02, 0.003, 0.004, 0.05)


def test_rgbe_quantisation_and_opencv_interop(tmp_path):
    """Our RGBE files: each channel within 2^-8 of the pixel's largest channel (measured
    0.39 %); OpenCV reads them, and we read OpenCV's run-length-encoded files."""
    rng = np.random.default_rng(0)
    image = (rng.uniform(0, 5, (21, 40, 3)) * rng.uniform(0.01, 100, (21, 40, 1))).astype(
        np.float32
    )
    write_hdr(tmp_path / "ours.hdr", image)
    ours = read_hdr(tmp_path / "ours.hdr")
    rel = np.abs(ours - image) / image.max(axis=-1, keepdims=True)
    assert rel.max() <= 2**-8 and rel.max() > 2**-10  # quantised, not exact
    cv = cv2.imread(str(tmp_path / "ours.hdr"), cv2.IMREAD_UNCHANGED)[..., ::-1]
    assert (np.abs(cv - ours) / image.max(axis=-1, keepdims=True)).max() <= 2**-8
    cv2.imwrite(str(tmp_path / "cv.hdr"), np.ascontiguousarray(image[..., ::-1]))
    data = (tmp_path / "cv.hdr").read_bytes()
    first_row = data[data.index(b"+X 40\n") + 6 :]
    assert first_row[:2] == b"\x02\x02"  # OpenCV writes run-length-encoded scanlines
    theirs = read_hdr(tmp_path / "cv.hdr")
    assert (np.abs(theirs - image) / image.max(axis=-1, keepdims=True)).max() <= 2**-8
    assert hdr_size(tmp_path / "cv.hdr") == (40, 21)


@pytest.mark.parametrize("depth", [3, 4])
def test_png16_reads_back_through_opencv(tmp_path, depth):
    """RGBA (NeRSP's azimuth maps) and RGB (NeISF's masks), read back as OpenCV reads them."""
    image = np.random.default_rng(1).integers(0, 65536, (5, 7, depth)).astype(np.uint16)
    write_png16(tmp_path / "a.png", image)
    back = cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_UNCHANGED)
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back, image[..., [2, 1, 0, 3][:depth]])  # OpenCV: B, G, R, A
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]  # no temporary left


def test_unknown_format_lists_the_names(tmp_path):
    with pytest.raises(ValueError, match=r"^format: unknown dataset format 'idr' \(known: 'auto'"):
        load_dataset(tmp_path, format="idr")
    for name in FORMATS:
        assert check_format(name) == name


def test_folder_of_no_known_layout(tmp_path):
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(FileNotFoundError, match="no transforms.json") as e:
        detect_format(tmp_path)
    assert "pandora" in str(e.value) and "\n" not in str(e.value)


def test_transforms_options_are_refused_by_other_formats(tmp_path):
    from nesp_s2l2.data.formats import load_dataset as load_format

    with pytest.raises(ValueError, match=r"^format 'pandora': unknown options \['image_key'\]"):
        load_format(tmp_path, "pandora", image_key="raw_file_path", dtype=torch.float32)
