"""NeRSP's layout (github.com/PRIS-CV/NeRSP, models/dataio/ours_data.py): round trip, a
polarizer seen by rolled cameras written as NeRSP's synthetic scenes are (Mitsuba's
camera-frame Stokes in .npy), the exported azimuth maps put through NeRSP's own tangent
formula, and the one-line errors."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
import torch

from nesp_s2l2.data import load_dataset, view_rays
from nesp_s2l2.data.formats import detect_format, export_dataset
from nesp_s2l2.data.formats.common import write_png16
from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.data.types import PolarDataset, View


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    dataset = analytic_scene(size=16, train_azimuths=8)
    out = tmp_path_factory.mktemp("nersp")
    export_dataset(dataset, "nersp", out)
    return dataset, out


def test_round_trip_is_exact_to_float32(exported):
    dataset, out = exported
    assert detect_format(out) == "nersp"
    back = load_dataset(out)
    world = torch.tensor(back.meta["world_from_format"])
    for split, views in dataset.splits.items():
        for a, b in zip(views, back.splits[split], strict=True):
            ra, rb = view_rays(a, torch.float64), view_rays(b, torch.float64)
            torch.testing.assert_close(rb.directions, ra.directions, atol=1e-6, rtol=0)
            torch.testing.assert_close(rb.camera_frames, ra.camera_frames, atol=1e-6, rtol=0)
            torch.testing.assert_close(
                rb.origins * world[0, 0] + world[:3, 3], ra.origins, atol=1e-5, rtol=0
            )
            torch.testing.assert_close(b.stokes[..., :3], a.stokes[..., :3], atol=0, rtol=0)
            assert not b.mask[..., 3].any()


def _mitsuba_camera_stokes(scene) -> np.ndarray:
    """(s0, s1, s2) of unit, fully polarized light in Mitsuba's camera frame (x = normalize(
    d × up), y = z × x, z = −d), as Mitsuba's stokes integrator writes NeRSP's synthetic data."""
    x = np.cross(scene.d, scene.up)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(-scene.d, x)
    angle = np.arctan2((scene.e * y).sum(-1), (scene.e * x).sum(-1))
    return np.stack([np.ones_like(angle), np.cos(2 * angle), np.sin(2 * angle)], axis=-1)


@pytest.mark.parametrize("roll_deg", [30.0, -30.0])
def test_rolled_camera_sees_the_polarizer_axis(tmp_path, scene_tools, roll_deg):
    scene = scene_tools.camera_scene(roll_deg)
    stokes = _mitsuba_camera_stokes(scene)
    for k, comp in enumerate(("s0", "s1", "s2")):
        (tmp_path / comp).mkdir()
        np.save(tmp_path / comp / "0000.npy", np.repeat(stokes[..., k : k + 1], 3, axis=-1))
    np.savez(
        tmp_path / "cameras.npz", world_mat_0=scene_tools.world_mat(scene), scale_mat_0=np.eye(4)
    )
    view = load_dataset(tmp_path, format="nersp").splits["train"][0]
    s = view.stokes[:, :, 0].double().numpy()
    aolp = 0.5 * np.arctan2(s[..., 2], s[..., 1])
    assert scene_tools.aolp_difference(aolp, scene.alpha).max() < math.radians(0.2)
    assert abs(aolp[7:9, 7:9].mean() - math.radians(-roll_deg)) < math.radians(0.2)


@pytest.mark.parametrize("roll_deg", [30.0, -30.0, 0.0])
def test_exported_azimuth_makes_nersps_tangent_perpendicular_to_the_e_field(
    tmp_path, scene_tools, roll_deg
):
    """NeRSP's diffuse constraint: the normal is perpendicular to t = r1 sin a − r2 cos a
    (r1, r2 the rows of its W2C from cv2.decomposeProjectionMatrix, a = the map's channel 0
    read with cv2.imread(..., -1) · π / 65535). For a diffuse surface the normal's image
    projection is the E-field's direction, so t must be perpendicular to the E-field."""
    cv2 = pytest.importorskip("cv2", reason="needs the [dofp] extra (OpenCV)")
    scene = scene_tools.camera_scene(roll_deg, size=16)
    stokes = np.zeros((16, 16, 3, 4), np.float32)
    stokes[..., :3] = _mitsuba_camera_stokes(scene)[:, :, None, :]
    view = View("v", torch.from_numpy(scene.c2w), 16, 16, 0.1, torch.from_numpy(stokes))
    view.intrinsics = view.camera_intrinsics().__class__(scene.fx, scene.fx, scene.cx, scene.cy)
    box = torch.tensor([[-1.0, -1, -1], [1, 1, 1]], dtype=torch.float64)
    export_dataset(PolarDataset("x", ["R", "G", "B"], {"train": [view]}, box), "nersp", tmp_path)
    azimuth = cv2.imread(str(tmp_path / "input_azimuth_maps" / "0000.png"), -1)[..., 0]
    a = np.pi * azimuth / 65535  # ours_data.py
    cams = np.load(tmp_path / "cameras.npz")
    P = (cams["world_mat_0"] @ cams["scale_mat_0"])[:3, :4]
    R = cv2.decomposeProjectionMatrix(P)[1]
    t = R[0] * np.sin(a)[..., None] - R[1] * np.cos(a)[..., None]
    assert np.abs((t * scene.e).sum(-1)).max() < 0.01
    # the wrong sense (a measured towards image up) fails it
    t_wrong = R[0] * np.sin(-a)[..., None] - R[1] * np.cos(-a)[..., None]
    if roll_deg:
        assert np.abs((t_wrong * scene.e).sum(-1)).max() > 0.5


@pytest.fixture
def folder(tmp_path, exported):
    root = tmp_path / "n"
    shutil.copytree(exported[1], root)
    return root


def test_missing_camera_key(folder):
    cams = dict(np.load(folder / "cameras.npz"))
    del cams["scale_mat_2"]
    np.savez(folder / "cameras.npz", **cams)
    with pytest.raises(ValueError, match=r"cameras.npz: missing key 'scale_mat_2'"):
        load_dataset(folder)


def test_view_count_mismatch(folder):
    (folder / "s2" / "0005.npy").unlink()
    with pytest.raises(
        ValueError,
        match=r"view counts do not match \(s0/\*.npy: 19, s1/\*.npy: 19, "
        r"s2/\*.npy: 18",
    ):
        load_dataset(folder)


def test_component_of_the_wrong_size(folder):
    np.save(folder / "s1" / "0003.npy", np.zeros((16, 15, 3), np.float32))
    with pytest.raises(ValueError, match=r"s1/0003.npy: shape \(16, 15, 3\), its s0 file has"):
        load_dataset(folder)


def test_object_masks_from_the_azimuth_alpha(folder):
    png = np.zeros((16, 16, 4), np.uint16)
    png[4:12, 4:12, 3] = 65535
    write_png16(folder / "input_azimuth_maps" / "0000.png", png)
    back = load_dataset(folder, format="nersp", mask_background=True)
    view = back.splits["train"][0]
    assert view.name == "0000"
    assert back.splits["train"][1].mask[..., :3].all()  # a map with alpha everywhere
    assert view.mask[4:12, 4:12, :, :3].all() and not view.mask[:4, :, :, :].any()
