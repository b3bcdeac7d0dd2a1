"""NeSpoF's real layout: round trip through the writer, physics written in NeSpoF's declared
measurement basis (independent of the writer), its world basis, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from nesp_s2l2.data import PolarDataset, View, split_rays
from nesp_s2l2.data.formats import nespof, nespof_export
from nesp_s2l2.data.poses import look_at
from nesp_s2l2.io.exr import write_exr_channels
from nesp_s2l2.stokes import aolp

WAVES = [450.0, 550.0]


def _tiny_spectral(seed: int = 0, size: tuple[int, int] = (6, 4)) -> PolarDataset:
    gen = torch.Generator().manual_seed(seed)
    w, h = size
    splits: dict[str, list[View]] = {}
    eyes = [(4.0, 0.5, 1.0), (-1.0, 2.5, 0.3), (0.2, -1.5, 2.0)]
    for i, (eye, split) in enumerate(zip(eyes, ("train", "val", "train"), strict=True)):
        c2w = torch.as_tensor(look_at(np.array(eye), np.zeros(3)))
        stokes = torch.randn(h, w, 2, 4, generator=gen)
        stokes[..., 0] = stokes[..., 1:].norm(dim=-1) + 0.1
        splits.setdefault(split, []).append(View(f"v{i}", c2w, w, h, math.radians(40.0), stokes))
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]], dtype=torch.float64)
    return PolarDataset("memory", ["450", "550"], splits, box, wavelengths_nm=list(WAVES))


def test_round_trip_recovers_stokes_and_rays(tmp_path: Path) -> None:
    ds = _tiny_spectral()
    nespof_export.export(ds, tmp_path)
    assert nespof.detect(tmp_path) and nespof.is_real(tmp_path)
    back = nespof.read(tmp_path)
    assert back.channels == ["450", "550"] and back.wavelengths_nm == WAVES
    for split in ds.splits:
        a, b = split_rays(ds, split, torch.float64), split_rays(back, split, torch.float64)
        assert torch.allclose(b.directions, a.directions, atol=1e-12)
        assert torch.allclose(b.origins, a.origins, atol=1e-12)
        # float32 EXR after a per-pixel rotation each way: float32 rounding
        assert torch.allclose(b.stokes, a.stokes, atol=1e-5)


def test_stored_values_are_in_nespofs_basis_not_ours(tmp_path: Path) -> None:
    """The file holds s2, s3 of the opposite sign on the optical axis (AoLP right → down)."""
    ds = _tiny_spectral(size=(2, 2))
    nespof_export.export(ds, tmp_path)
    from nesp_s2l2.io.exr import read_stokes_exr

    stored = read_stokes_exr(tmp_path / "exr" / "000" / "450.exr", [""])[:, :, 0]
    ours = ds.splits["train"][0].stokes[:, :, 0].numpy()
    # 2 x 2 pixels of a 40 deg view: the frames differ by < 1 deg, s2 flips
    assert np.allclose(stored[..., 0], ours[..., 0], atol=1e-6)
    assert np.allclose(stored[..., 3], -ours[..., 3], atol=1e-6)
    assert np.corrcoef(stored[..., 2].ravel(), ours[..., 2].ravel())[0, 1] < -0.9


# --- physics ---------------------------------------------------------------------------------


@pytest.mark.parametrize("roll_deg", [30.0, -30.0])
@pytest.mark.parametrize("world", ["z_up", "rotated"])
def test_nespof_rolled_camera_reads_plus_roll_in_its_basis_minus_roll_in_ours(
    tmp_path: Path, scene_tools, roll_deg: float, world: str
) -> None:
    """A source polarized along world x seen by a camera looking along +y, rolled by ψ.
    NeSpoF's basis measures the AoLP from image right towards image DOWN: +ψ in the file;
    ours, from right towards up: −ψ."""
    rot = None if world == "z_up" else scene_tools.world_rotation(5)
    scene = scene_tools.camera_scene(roll_deg, rotation=rot)
    psi = math.radians(roll_deg)
    right, up, forward, axis = scene.right, scene.up, scene.forward, scene.axis
    down = -up
    alpha = math.atan2(float(axis @ down), float(axis @ right))  # NeSpoF's measured AoLP
    h, w, f = 4, 4, 2000.0  # narrow view: the per-pixel bases agree to 1e-3 deg
    (tmp_path / "exr" / "view0").mkdir(parents=True)
    for wave in (450, 550):
        write_exr_channels(
            tmp_path / "exr" / "view0" / f"{wave}.exr",
            {
                "s0": np.ones((h, w), np.float32),
                "s1": np.full((h, w), math.cos(2 * alpha), np.float32),
                "s2": np.full((h, w), math.sin(2 * alpha), np.float32),
                "s3": np.zeros((h, w), np.float32),
            },
        )
    cv = np.stack([right, down, forward], 1)  # COLMAP c2w columns; LLFF: [down, right, back]
    pose = np.stack([cv[:, 1], cv[:, 0], -cv[:, 2], scene.c2w[:3, 3], [h, w, f]], 1)
    np.save(tmp_path / "poses_bounds.npy", np.concatenate([pose.ravel(), [1.0, 3.0]])[None])
    ds = nespof.read(tmp_path)
    assert math.isclose(alpha, psi, abs_tol=1e-12)
    got = aolp(ds.splits["train"][0].stokes.double())
    diff = torch.remainder(got + psi + math.pi / 2, math.pi) - math.pi / 2
    assert diff.abs().max() < math.radians(0.01)


def test_world_basis_agrees_with_the_camera_only_for_aligned_cameras() -> None:
    """NeSpoF's meas2tgt rotation (the Duff frame of the viewing direction, in the world vs in
    the camera): 0 for a camera whose axes are the world's; the roll for a camera rolled about
    a view along world −z; and a jump across a horizontal view in a z-up world."""
    v = torch.tensor([[0.0, 0.0, -1.0]], dtype=torch.float64)
    assert nespof.world_basis_angle(torch.eye(4), v).abs().max() < 1e-12
    for roll in (math.radians(30), math.radians(-30)):
        c2w = torch.eye(4, dtype=torch.float64)
        c2w[:3, :3] = torch.tensor(
            [[math.cos(roll), -math.sin(roll), 0], [math.sin(roll), math.cos(roll), 0], [0, 0, 1]],
            dtype=torch.float64,
        )
        # the measured x turned by the roll, the world x not: turn back, +roll about v = -z
        assert nespof.world_basis_angle(c2w, v).item() == pytest.approx(roll, abs=1e-12)
    # z-up world, camera looking horizontally at azimuth 45 deg (our seam scene's cameras): a
    # ray just above and one just below the horizon get world bases 90 deg apart, so NeSpoF's
    # (s1, s2) targets change sign across the horizon (docs/conventions.md, Duff frame)
    c2w = torch.as_tensor(look_at(np.zeros(3), np.array([1.0, 1.0, 0.0])))
    rays = torch.tensor([[0.0, 1e-3, -1.0], [0.0, -1e-3, -1.0]], dtype=torch.float64)
    rays = rays / rays.norm(dim=-1, keepdim=True)
    a_above, a_below = nespof.world_basis_angle(c2w, rays).tolist()
    jump = math.remainder(a_above - a_below, math.pi)
    assert abs(abs(jump) - math.pi / 2) < 1e-2


# --- bad input -------------------------------------------------------------------------------


def test_poses_bounds_not_n_by_17(tmp_path: Path) -> None:
    nespof_export.export(_tiny_spectral(), tmp_path)
    np.save(tmp_path / "poses_bounds.npy", np.zeros((3, 3, 5)))
    with pytest.raises(ValueError, match=r"poses_bounds\.npy: poses_bounds must be N x 17"):
        nespof.read(tmp_path)


def test_view_count_mismatch(tmp_path: Path) -> None:
    nespof_export.export(_tiny_spectral(), tmp_path)
    (tmp_path / "exr" / "003").mkdir()
    with pytest.raises(ValueError, match=r"exr: 4 view folders, but poses_bounds\.npy has 3"):
        nespof.read(tmp_path)


def test_image_of_the_wrong_size(tmp_path: Path) -> None:
    nespof_export.export(_tiny_spectral(), tmp_path)
    write_exr_channels(
        tmp_path / "exr" / "001" / "550.exr",
        {f"s{k}": np.zeros((3, 6), np.float32) for k in range(4)},
    )
    with pytest.raises(ValueError, match=r"001/550\.exr: image is 6x3 pixels, .*row 1 \(hwf\)"):
        nespof.read(tmp_path)


def test_writer_needs_wavelength_channels(tmp_path: Path) -> None:
    ds = _tiny_spectral()
    ds.wavelengths_nm = None
    with pytest.raises(ValueError, match="one EXR per wavelength"):
        nespof_export.export(ds, tmp_path)
