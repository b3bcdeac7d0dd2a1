"""NeISF's layout: round trip through the writer, and physics written the way NeISF's own data
is written (Stokes from four polarizer images, poses the LLFF way), independent of the writer."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from nesp_s2l2.data import PolarDataset, View, split_rays
from nesp_s2l2.data.formats import neisf, neisf_export
from nesp_s2l2.data.poses import look_at
from nesp_s2l2.data.types import Intrinsics
from nesp_s2l2.io.exr import write_exr_channels
from nesp_s2l2.stokes import aolp


def _tiny_dataset(seed: int = 0, size: tuple[int, int] = (6, 4)) -> PolarDataset:
    """Three cameras around the origin (one far, so the writer must rescale), random Stokes."""
    gen = torch.Generator().manual_seed(seed)
    w, h = size
    splits: dict[str, list[View]] = {}
    eyes = [(4.0, 0.5, 1.0), (-1.0, 2.5, 0.3), (0.2, -1.5, 2.0)]
    for i, (eye, split) in enumerate(zip(eyes, ("train", "train", "test"), strict=True)):
        c2w = torch.as_tensor(look_at(np.array(eye), np.zeros(3)))
        stokes = torch.randn(h, w, 3, 4, generator=gen)
        stokes[..., 0] = stokes[..., 1:].norm(dim=-1) + 0.1
        mask = torch.ones(h, w, 3, 4, dtype=torch.bool)
        mask[0, 0, 1] = False  # one colour of one pixel not observed
        splits.setdefault(split, []).append(
            View(f"v{i}", c2w, w, h, math.radians(40.0), stokes, None, mask)
        )
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]], dtype=torch.float64)
    return PolarDataset("memory", ["R", "G", "B"], splits, box)


def test_round_trip_recovers_stokes_rays_masks_and_splits(tmp_path: Path) -> None:
    ds = _tiny_dataset()
    neisf_export.export(ds, tmp_path)
    assert neisf.detect(tmp_path)
    back = neisf.read(tmp_path)
    scale = back.meta["world_scale"]
    assert scale == pytest.approx(3.0 / 1.1 / math.sqrt(16 + 0.25 + 1))  # NeISF normalisation
    for split in ds.splits:
        a, b = split_rays(ds, split, torch.float64), split_rays(back, split, torch.float64)
        assert torch.allclose(b.directions, a.directions, atol=1e-12)
        assert torch.allclose(b.origins, scale * a.origins, atol=1e-12)
        assert torch.allclose(b.camera_frames, a.camera_frames, atol=1e-12)
        # float32 EXR: s0..s2 exact; s3 is not stored and masked
        assert torch.equal(b.stokes[..., :3].float(), a.stokes[..., :3].float())
        assert not b.mask[..., 3].any()
        expected = a.mask[..., :3].all(-1, keepdim=True).expand(-1, -1, 3)
        assert torch.equal(b.mask[..., :3], expected)
    assert torch.allclose(back.scene_bbox, scale * ds.scene_bbox)


def test_mask_is_what_neisfs_loader_reads(tmp_path: Path) -> None:
    """NeISF reads masks with cv2.imread(-1) / 65535 > 0.999 and reshapes to (-1, 3)."""
    cv2 = pytest.importorskip("cv2")
    neisf_export.export(_tiny_dataset(), tmp_path)
    raw = cv2.imread(str(tmp_path / "masks" / "img_001.png"), -1)
    assert raw.dtype == np.uint16 and raw.shape == (4, 6, 3)
    valid = raw / 65535.0 > 0.999
    assert valid[0, 0].tolist() == [True, False, True]  # only G of pixel (0, 0) unobserved
    assert valid[1:].all()
    rows = np.load(tmp_path / "poses_bounds.npy")
    assert rows.shape == (3, 17)
    assert rows[0, [4, 9, 14]].tolist() == pytest.approx([4, 6, 3.0 / math.tan(math.radians(20))])


# --- physics: a polarizer seen by a rolled camera, written as NeISF's data is written --------


def _write_neisf_view(root: Path, index: int, c2w_opencv: np.ndarray, hwf, stokes3) -> np.ndarray:
    """One view the way NeISF's README builds it; returns its poses_bounds row."""
    name = f"img_{index + 1:03d}"
    for k in range(3):
        (root / f"images_s{k}").mkdir(parents=True, exist_ok=True)
        write_exr_channels(root / f"images_s{k}" / f"{name}.exr", {c: stokes3[k] for c in "RGB"})
    # LLFF imgs2poses: COLMAP c2w [right, down, forward] -> [down, right, back]
    cv = c2w_opencv
    pose = np.stack([cv[:3, 1], cv[:3, 0], -cv[:3, 2], cv[:3, 3], np.asarray(hwf, float)], 1)
    return np.concatenate([pose.ravel(), [0.0, 0.0]])


def _polarizer_capture(right: np.ndarray, up: np.ndarray, axis: np.ndarray, shape):
    """s0, s1, s2 from four polarizer images (NeISF README): the polarizer at angle θ lies
    along cos θ · right + sin θ · up of the image plane; a fully polarized source along
    ``axis`` passes cos² of the angle between them (Malus)."""
    intensity = {}
    for theta in (0, 45, 90, 135):
        t = math.radians(theta)
        a = math.cos(t) * right + math.sin(t) * up
        intensity[theta] = np.full(shape, float(np.dot(a, axis)) ** 2, np.float32)
    s0 = (intensity[0] + intensity[45] + intensity[90] + intensity[135]) / 2
    return s0, intensity[0] - intensity[90], intensity[45] - intensity[135]


@pytest.mark.parametrize("roll_deg", [30.0, -30.0])
@pytest.mark.parametrize("world", ["z_up", "rotated"])
def test_neisf_rolled_camera_sees_the_polarizer_axis_at_minus_roll(
    tmp_path: Path, scene_tools, roll_deg: float, world: str
) -> None:
    """A camera looking along +y at a source polarized along world x, rolled by ψ
    (right' = cos ψ right + sin ψ up): the axis is at −ψ from image right towards image up.
    The same in a world that is not z-up (everything rotated): NeISF has no world Stokes frame."""
    rot = None if world == "z_up" else scene_tools.world_rotation(3)
    scene = scene_tools.camera_scene(roll_deg, rotation=rot)
    psi = math.radians(roll_deg)
    right, up, forward, axis = scene.right, scene.up, scene.forward, scene.axis
    c2w_cv = np.eye(4)
    c2w_cv[:3, :3] = np.stack([right, -up, forward], 1)  # OpenCV: right, down, forward
    c2w_cv[:3, 3] = scene.c2w[:3, 3]
    h, w, f = 4, 4, 2000.0  # a narrow view: every pixel's frame is the image axes to 1e-3 deg
    row = _write_neisf_view(
        tmp_path, 0, c2w_cv, (h, w, f), _polarizer_capture(right, up, axis, (h, w))
    )
    np.save(tmp_path / "poses_bounds.npy", row[None])
    ds = neisf.read(tmp_path)
    view = ds.splits["train"][0]
    got = aolp(view.stokes[:, :, 0].double())
    expected = -psi
    diff = torch.remainder(got - expected + math.pi / 2, math.pi) - math.pi / 2
    assert diff.abs().max() < math.radians(0.01), math.degrees(got[0, 0])
    assert torch.allclose(view.stokes[..., 0, 0], torch.ones(h, w))  # s0 = source intensity
    # rays: pixel (row 0, col 0) centre is at (0.5 - W/2, 0.5 - H/2) = (-1.5, -1.5) px
    d = split_rays(ds, "train", torch.float64).directions[0].numpy()
    want = forward + (-1.5 / f) * right + (1.5 / f) * up
    assert np.allclose(d, want / np.linalg.norm(want), atol=1e-12)


# --- bad input -------------------------------------------------------------------------------


def test_poses_bounds_not_n_by_17(tmp_path: Path) -> None:
    neisf_export.export(_tiny_dataset(), tmp_path)
    np.save(tmp_path / "poses_bounds.npy", np.zeros((3, 15)))
    with pytest.raises(
        ValueError, match=r"poses_bounds\.npy: poses_bounds must be N x 17.*\(3, 15\)"
    ):
        neisf.read(tmp_path)


def test_view_count_mismatch(tmp_path: Path) -> None:
    neisf_export.export(_tiny_dataset(), tmp_path)
    (tmp_path / "images_s1" / "img_003.exr").unlink()
    with pytest.raises(ValueError, match=r"images_s1: 2 EXR images, but poses_bounds\.npy has 3"):
        neisf.read(tmp_path)


def test_image_of_the_wrong_size(tmp_path: Path) -> None:
    neisf_export.export(_tiny_dataset(), tmp_path)
    write_exr_channels(
        tmp_path / "images_s2" / "img_002.exr", {c: np.zeros((5, 6), np.float32) for c in "RGB"}
    )
    with pytest.raises(ValueError, match=r"img_002\.exr: image is 6x5 pixels, .*hwf.* height 4"):
        neisf.read(tmp_path)


def test_writer_refuses_what_neisf_cannot_hold(tmp_path: Path) -> None:
    ds = _tiny_dataset(size=(5, 4))
    with pytest.raises(ValueError, match="view 'v0': NeISF needs even width and height, got 5x4"):
        neisf_export.export(ds, tmp_path)
    ds = _tiny_dataset()
    ds.splits["train"][0].intrinsics = Intrinsics(5.0, 5.0, 3.2, 2.0)
    with pytest.raises(ValueError, match="principal point"):
        neisf_export.export(ds, tmp_path)
