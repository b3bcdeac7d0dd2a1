"""Physical checks of the Stokes frame written to the dataset (docs/conventions.md, Mitsuba camera
frame: z = −d, x = normalize(d × up_cam), y = z × x; AoLP from x towards y).

1. A mirror reflects unpolarized light with the E-field preferentially perpendicular to the
   plane of incidence (s-polarization), i.e. along d × n. The AoLP rendered at the centre
   pixel must be the angle of d × n in the loader's camera frame, within 1°.
2. The polarizer dome of the seam scenes polarizes the sky along the horizontal tangent: a
   level camera sees AoLP 0 (along x) with DoP ≈ 1 above the horizon.
3. The world pose rotates the content and the cameras together: camera-frame Stokes images
   do not change.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from data_gen.config import parse_config
from data_gen.dataset import generate
from nesp_s2l2.data import load_dataset, view_rays
from nesp_s2l2.stokes import aolp, degree_of_polarization
from tests.core.core_helpers import euler_xyz_deg

pytestmark = pytest.mark.mitsuba


def _rotation_to(n: np.ndarray) -> np.ndarray:
    """A rotation taking +z to n."""
    n = n / np.linalg.norm(n)
    t = np.cross(n, [0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.cross(n, [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    return np.stack((t, np.cross(n, t), n), axis=-1)


@pytest.mark.parametrize(
    ("incidence_deg", "plane_deg", "metal"), [(65.0, 36.87, "Al"), (70.0, -61.0, "Al")]
)
def test_mirror_reflection_is_s_polarized(tmp_path, make_config, incidence_deg, plane_deg, metal):
    # camera at the origin looking along +x (d = +x), world up +z
    d = np.array([1.0, 0.0, 0.0])
    ti, tp = math.radians(incidence_deg), math.radians(plane_deg)
    # mirror normal facing the camera, at incidence angle ti, tilted out of the x-z plane
    n = np.array([-math.cos(ti), math.sin(ti) * math.sin(tp), math.sin(ti) * math.cos(tp)])
    rot = _rotation_to(n)
    cfg = parse_config(
        make_config(
            render={
                "width": 3,
                "height": 3,
                "spp": 4,
                "max_depth": 3,
                "fov_deg": 1.0,
                "variant": "scalar_spectral_polarized",
            },
            cameras={
                "target": [3.0, 0.0, 0.0],
                "radius": 3.0,
                "groups": [{"split": "test", "placement": "orbit", "azimuths_deg": [180.0]}],
            },
            materials={"mirror": {"type": "conductor", "material": metal}},
            emitters=[{"type": "constant", "radiance": 1.0}],
            objects=[
                {
                    "shape": "rectangle",
                    "center": [3.0, 0.0, 0.0],
                    "size": [4, 4],
                    "euler_xyz_deg": euler_xyz_deg(rot),
                    "material": "mirror",
                }
            ],
        ),
        "mirror.yaml",
    )
    generate(cfg, tmp_path / "mirror", previews=False, progress=False)
    view = load_dataset(tmp_path / "mirror").splits["test"][0]
    np.testing.assert_allclose(view.c2w[:3, 3].numpy(), 0.0, atol=1e-12)
    rays = view_rays(view, torch.float64)
    centre = 1 * 3 + 1
    frame = rays.camera_frames[centre].numpy()
    np.testing.assert_allclose(rays.directions[centre].numpy(), d, atol=1e-12)
    s_pol = np.cross(d, n)
    expected = math.atan2(s_pol @ frame[:, 1], s_pol @ frame[:, 0])
    stokes = view.stokes[1, 1].to(torch.float64)  # (C, 4)
    assert bool((degree_of_polarization(stokes) > 0.02).all())
    for angle in aolp(stokes).tolist():
        diff = (angle - expected + math.pi / 2) % math.pi - math.pi / 2
        assert abs(math.degrees(diff)) < 1.0, (math.degrees(angle), math.degrees(expected))


def test_polarizer_dome_polarizes_the_sky_horizontally(tmp_path, make_config):
    cfg = parse_config(
        make_config(
            render={
                "width": 8,
                "height": 8,
                "spp": 4,
                "max_depth": 3,
                "variant": "scalar_spectral_polarized",
            },
            cameras={
                "target": [0, 0, 1],
                "radius": 4.0,
                "groups": [{"split": "train", "placement": "orbit", "azimuths_deg": [35.0, 160.0]}],
            },
            materials={"pol": {"type": "polarizer", "theta_deg": 0}},
            objects=[{"shape": "sphere", "radius": 40, "material": "pol", "background": True}],
            scene_bbox=[[-1, -1, 0], [1, 1, 2]],
        ),
        "dome.yaml",
    )
    generate(cfg, tmp_path / "dome", previews=False, progress=False)
    for view in load_dataset(tmp_path / "dome").splits["train"]:
        sky = view.stokes.to(torch.float64)
        assert float(degree_of_polarization(sky).min()) > 0.99
        assert float(aolp(sky).abs().max()) < math.radians(1.0)


def test_world_pose_leaves_camera_frame_stokes_unchanged(tmp_path, make_config):
    def dataset(pose):
        cfg = parse_config(
            make_config(
                render={
                    "width": 16,
                    "height": 16,
                    "spp": 16,
                    "max_depth": 4,
                    "variant": "scalar_spectral_polarized",
                },
                cameras={
                    "target": [0, 0, 1],
                    "radius": 4.0,
                    "groups": [
                        {
                            "split": "train",
                            "placement": "orbit",
                            "azimuths_deg": [20.0, 110.0],
                            "elevation_deg": 10,
                        }
                    ],
                },
                world_pose={"euler_xyz_deg": pose},
                materials={
                    "pol": {"type": "polarizer"},
                    "gold": {"type": "conductor", "material": "Au"},
                    "red": {
                        "type": "pplastic",
                        "diffuse_reflectance": [0.6, 0.1, 0.1],
                        "alpha": 0.1,
                    },
                },
                objects=[
                    {"shape": "sphere", "center": [0, 0.6, 1], "radius": 0.5, "material": "gold"},
                    {
                        "shape": "box",
                        "center": [0, -0.6, 1],
                        "size": [0.6, 0.6, 0.6],
                        "euler_xyz_deg": [0, 0, 30],
                        "material": "red",
                    },
                    {"shape": "sphere", "radius": 40, "material": "pol", "background": True},
                ],
            ),
            f"pose{pose}.yaml",
        )
        generate(
            cfg, tmp_path / f"pose_{len(list(tmp_path.iterdir()))}", previews=False, progress=False
        )
        return load_dataset(tmp_path / f"pose_{len(list(tmp_path.iterdir())) - 1}")

    plain, posed = dataset([0, 0, 0]), dataset([30.0, -50.0, 75.0])
    rot = torch.tensor(posed.meta["world_pose"]["rotation"], dtype=torch.float64)
    for a, b in zip(plain.splits["train"], posed.splits["train"], strict=True):
        torch.testing.assert_close(b.c2w[:3, :], rot @ a.c2w[:3, :])
        diff = (a.stokes - b.stokes).abs().mean() / a.stokes[..., 0].abs().mean()
        assert float(diff) < 1e-3, float(diff)  # same sample streams: rounding level
    # the content box turns with the world (box of the rotated corners)
    assert not torch.allclose(plain.scene_bbox, posed.scene_bbox)
