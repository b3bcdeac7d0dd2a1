"""The loader's rays are Mitsuba's own: checked against ``sensor.sample_ray`` to 1e-5.

Full chain: config → generate (poses and nerfstudio-style fl_x, fl_y, cx, cy written to
transforms.json) → load_dataset → view_rays, compared pixel by pixel with the Mitsuba sensor
placed at the pose each view was rendered from. Pixel (row, col) ↔ film sample
((col + 0.5) / W, (row + 0.5) / H), row 0 at the top. The Stokes frame the loader builds from
the camera axes is the one Mitsuba's ``stokes`` integrator rotates its output into
(stokes.cpp: target basis x = d × (sensor to_world · (0, 1, 0)), z = −d), also to 1e-5.
"""

from __future__ import annotations

import mitsuba as mi
import numpy as np
import pytest
import torch

from data_gen.cameras import euler_xyz_matrix
from data_gen.config import parse_config
from data_gen.dataset import generate
from data_gen.render import ViewRenderer
from nesp_s2l2.data import load_dataset, view_rays

pytestmark = pytest.mark.mitsuba


@pytest.mark.slow
def test_rays_match_sample_ray(tmp_path, make_config):
    cfg = parse_config(
        make_config(
            render={
                "width": 9,
                "height": 6,
                "spp": 1,
                "max_depth": 2,
                "fov_deg": 55,
                "variant": "scalar_spectral_polarized",
            },
            cameras={
                "target": [0.3, -0.2, 1.0],
                "radius": 3.5,
                "groups": [
                    {"split": "train", "placement": "orbit", "count": 2, "elevation_deg": 25},
                    {"split": "test", "placement": "upper_hemisphere", "count": 2},
                    {"split": "val", "placement": "full_sphere", "count": 2},
                ],
            },
            world_pose={"euler_xyz_deg": [20, -35, 70]},
        ),
        "rays.yaml",
    )
    generate(cfg, tmp_path / "ds", previews=False, progress=False)
    ds = load_dataset(tmp_path / "ds")
    views = [v for split in ("train", "val", "test") for v in ds.splits[split]]
    assert len(views) == 6
    rot = euler_xyz_matrix(cfg.world_pose.euler_xyz_deg)
    renderer = ViewRenderer(cfg, 9, 6, 1, "scalar_spectral_polarized", rot, views[0].c2w.numpy())
    sensor = renderer.sensor
    near = float(renderer._params["camera.near_clip"])
    for view in views:
        renderer.set_pose(view.c2w.numpy())
        rays = view_rays(view, torch.float64)
        centre = view.c2w[:3, 3].numpy()
        forward = -view.c2w[:3, 2].numpy()
        for row in range(view.height):
            for col in range(view.width):
                ray, _ = sensor.sample_ray(
                    0.0, 0.5, [(col + 0.5) / view.width, (row + 0.5) / view.height], [0.5, 0.5]
                )
                i = row * view.width + col
                d = rays.directions[i].numpy()
                np.testing.assert_allclose(np.array(ray.d), d, atol=1e-5)
                # Mitsuba starts the ray on the near-clip plane: o + (near / (d . fwd)) d
                o = rays.origins[i].numpy()
                np.testing.assert_allclose(o, centre, atol=1e-12)
                expected_o = o + near / float(d @ forward) * d
                np.testing.assert_allclose(np.array(ray.o), expected_o, atol=1e-5)
                # Mitsuba's camera Stokes frame of this ray
                vertical = np.array(sensor.world_transform() @ mi.ScalarVector3f(0.0, 1.0, 0.0))
                x_mi = np.cross(np.array(ray.d), vertical)
                x_mi /= np.linalg.norm(x_mi)
                frame = rays.camera_frames[i].numpy()
                np.testing.assert_allclose(frame[:, 0], x_mi, atol=1e-5)
                np.testing.assert_allclose(frame[:, 2], -np.array(ray.d), atol=1e-5)
                np.testing.assert_allclose(frame[:, 1], np.cross(-np.array(ray.d), x_mi), atol=1e-5)
        assert view.intrinsics is not None  # read from fl_x, fl_y, cx, cy
        # the sensor's up vector is the frame's reference (x = d x up)
        up = np.array(sensor.world_transform() @ mi.ScalarVector3f(0.0, 1.0, 0.0))
        np.testing.assert_allclose(up, view.c2w[:3, 1].numpy(), atol=1e-6)
