"""PANDORA's layout (github.com/akshatdave/pandora, dataio/Ours.py): export → import round
trip, a polarizer seen by rolled cameras written the way PANDORA's captures are (polanalyser's
calcStokes of the four polarizer images, HDRs s0, s0 + s1, s0 + s2), PANDORA's world-referenced
model frame against the camera frame, and the one-line errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from nesp_s2l2.data import load_dataset, view_rays
from nesp_s2l2.data.formats import detect_format, export_dataset
from nesp_s2l2.data.formats.radiance_hdr import write_hdr
from nesp_s2l2.data.synthetic import analytic_scene


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    dataset = analytic_scene(size=16, train_azimuths=8)
    out = tmp_path_factory.mktemp("pandora")
    export_dataset(dataset, "pandora", out)
    return dataset, out


def test_round_trip_recovers_rays_and_stokes(exported):
    """Rays to float32 rounding (after the IDR normalization, meta world_from_format);
    s0 within 2^-8 of the pixel's brightest channel, s1, s2 (differences of two RGBE files)
    within 2 · 2^-8 of the brightest of s0 and s0 + s1 / s0 + s2 (measured: 0.57 %)."""
    dataset, out = exported
    assert detect_format(out) == "pandora"
    back = load_dataset(out)
    assert {k: len(v) for k, v in back.splits.items()} == {
        k: len(v) for k, v in dataset.splits.items()
    }
    world = torch.tensor(back.meta["world_from_format"])
    box = back.scene_bbox * world[0, 0] + world[:3, 3]
    torch.testing.assert_close(box, dataset.scene_bbox.double(), atol=1e-6, rtol=0)
    for split, views in dataset.splits.items():
        for a, b in zip(views, back.splits[split], strict=True):
            ra, rb = view_rays(a, torch.float64), view_rays(b, torch.float64)
            torch.testing.assert_close(rb.directions, ra.directions, atol=1e-6, rtol=0)
            torch.testing.assert_close(rb.camera_frames, ra.camera_frames, atol=1e-6, rtol=0)
            origins = rb.origins * world[0, 0] + world[:3, 3]
            torch.testing.assert_close(origins, ra.origins, atol=1e-5, rtol=0)
            s, t = a.stokes.double(), b.stokes.double()
            peak0 = s[..., 0].amax(dim=-1, keepdim=True)
            assert ((t[..., 0] - s[..., 0]).abs() <= 2**-8 * peak0).all()
            for k in (1, 2):
                peak = torch.maximum(peak0, (s[..., 0] + s[..., k]).amax(-1, keepdim=True))
                assert ((t[..., k] - s[..., k]).abs() <= 2 * 2**-8 * peak).all()
            assert not b.mask[..., 3].any() and b.mask[..., :3].all()


def _write_capture(root, scene, scene_tools, pa):
    """A PANDORA capture of ``scene``: polanalyser's Stokes of the four polarizer images,
    stored as PANDORA stores them (HDRs of s0, s0 + s1, s0 + s2, RGB), IDR cameras.npz."""
    angles = (90.0, 45.0, 135.0, 0.0)  # src/acquisition.py preprocess_raw
    images = [scene_tools.intensities(scene.alpha, t) for t in angles]
    s = pa.calcStokes(images, np.deg2rad(angles))
    (root / "images_stokes").mkdir()
    rgb = [
        np.repeat(v[..., None], 3, axis=-1)
        for v in (s[..., 0], s[..., 0] + s[..., 1], s[..., 0] + s[..., 2])
    ]
    for suffix, image in zip(("s0", "s0p1", "s0p2"), rgb, strict=True):
        write_hdr(root / "images_stokes" / f"01_{suffix}.hdr", image)
    np.savez(root / "cameras.npz", world_mat_1=scene_tools.world_mat(scene), scale_mat_1=np.eye(4))


@pytest.mark.parametrize("roll_deg", [30.0, -30.0, 0.0])
def test_rolled_camera_sees_the_polarizer_axis(tmp_path, scene_tools, roll_deg):
    """A horizontal polarizer seen by a camera rolled by ψ is at AoLP −ψ on its image; the
    import gives that angle with its sign, and the E-field it implies in the world (through
    the view's rays and camera frames) is the polarizer's axis."""
    pa = pytest.importorskip("polanalyser", reason="needs the [dofp] extra")
    scene = scene_tools.camera_scene(roll_deg)
    _write_capture(tmp_path, scene, scene_tools, pa)
    view = load_dataset(tmp_path, format="pandora").splits["train"][0]
    s = view.stokes[:, :, 0].double().numpy()
    aolp = 0.5 * np.arctan2(s[..., 2], s[..., 1])
    assert scene_tools.aolp_difference(aolp, scene.alpha).max() < math.radians(0.5)
    centre = aolp[7:9, 7:9].mean()
    assert abs(centre - math.radians(-roll_deg)) < math.radians(0.5)
    frames = view_rays(view, torch.float64).camera_frames.numpy().reshape(16, 16, 3, 3)
    e = np.cos(aolp)[..., None] * frames[..., 0] + np.sin(aolp)[..., None] * frames[..., 1]
    assert np.abs(np.abs((e * scene.e).sum(-1)) - 1).max() < 1e-3


def _pandora_model_aolp(d: np.ndarray, e: np.ndarray) -> np.ndarray:
    """The AoLP of E-field ``e`` in the frame PANDORA's model renders Stokes in
    (src/polarization.py stokes_from_normal_rad): o = −d, x_o = normalize(−o_y, o_x, 0),
    y_o = x_o × o, and s2 = −ρ sin 2φ, i.e. angles from x_o towards −y_o."""
    o = -d
    x_o = np.stack([-o[..., 1], o[..., 0], np.zeros_like(o[..., 0])], axis=-1)
    x_o /= np.linalg.norm(x_o, axis=-1, keepdims=True)
    y_o = np.cross(x_o, o)
    return np.arctan2(-(e * y_o).sum(-1), (e * x_o).sum(-1))


@pytest.mark.parametrize(
    ("roll_deg", "world_up", "offset_deg"),
    [(0.0, "z", 0.0), (30.0, "z", 30.0), (-30.0, "z", -30.0), (0.0, "y", 90.0)],
)
def test_pandora_model_frame_agrees_with_the_camera_only_unrolled_in_z_up(
    scene_tools, roll_deg, world_up, offset_deg
):
    """PANDORA fits its world-referenced model Stokes to the camera-frame HDRs. They agree for
    an unrolled camera in a z-up world; a camera rolled by ψ puts the model's AoLP ψ away from
    the data's, and a y-up world (looking along x) 90° away: s1 flips sign, so diffuse and
    specular polarization swap (what a user of PANDORA's code would get wrong there)."""
    scene = scene_tools.camera_scene(roll_deg, world_up=world_up, axis=(0.3, 0.4, 0.5))
    model = _pandora_model_aolp(scene.d, scene.e)
    offset = (model - scene.alpha + np.pi / 2) % np.pi - np.pi / 2
    expected = (math.radians(offset_deg) + np.pi / 2) % np.pi - np.pi / 2
    assert scene_tools.aolp_difference(offset, np.full_like(offset, expected)).max() < 0.01


@pytest.fixture
def capture(tmp_path, exported):
    """A copy of the exported folder that a test may break."""
    import shutil

    root = tmp_path / "p"
    shutil.copytree(exported[1], root)
    return root


def test_missing_camera_key(capture):
    cams = dict(np.load(capture / "cameras.npz"))
    del cams["world_mat_03"]
    np.savez(capture / "cameras.npz", **cams)
    with pytest.raises(ValueError, match=r"cameras.npz: missing key 'world_mat_03'") as e:
        load_dataset(capture)
    assert "\n" not in str(e.value)


def test_view_count_mismatch(capture):
    (capture / "images_stokes" / "04_s0p1.hdr").unlink()
    with pytest.raises(ValueError, match=r"view counts do not match .*s0p1.hdr: 18") as e:
        load_dataset(capture)
    assert "\n" not in str(e.value)


def test_hdr_of_the_wrong_size(capture):
    write_hdr(capture / "images_stokes" / "02_s0p2.hdr", np.ones((16, 15, 3), np.float32))
    with pytest.raises(ValueError, match=r"02_s0p2.hdr: HDR is 15x16 pixels, 02_s0.hdr 16x16"):
        load_dataset(capture)
    for suffix in ("s0", "s0p1", "s0p2"):
        write_hdr(capture / "images_stokes" / f"02_{suffix}.hdr", np.ones((8, 12, 3), np.float32))
    with pytest.raises(ValueError, match=r"02_s0.hdr: HDR is 12x8 pixels, not the aspect"):
        load_dataset(capture)
