"""load_dataset on both layouts (ours and NeSpoF's), view_rays / split_rays conventions."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from nesp_s2l2.data import load_dataset, pixel_directions, split_rays, view_rays
from nesp_s2l2.data.types import View
from nesp_s2l2.frames import camera_frame
from nesp_s2l2.io.exr import write_exr_channels, write_stokes_exr
from tests.data.data_helpers import look_at


def _poses(n: int) -> list[np.ndarray]:
    return [
        look_at([4 * math.cos(a), 4 * math.sin(a), 1.0 + 0.3 * i], [0, 0, 1])
        for i, a in enumerate(np.linspace(0.3, 5.0, n))
    ]


def _stokes(h, w, c, seed):
    rng = np.random.default_rng(seed)
    s = rng.normal(size=(h, w, c, 4)).astype(np.float32)
    s[..., 0] = 3.0 + np.abs(s[..., 0])
    return s


def _write_ours(root, h=6, w=8, splits=(("train", 3), ("test", 2))):
    frames, images = [], {}
    i = 0
    for split, n in splits:
        (root / split).mkdir()
        for pose in _poses(n):
            name = f"{split}_{i:03d}"
            images[name] = _stokes(h, w, 3, i)
            write_stokes_exr(root / split / f"{name}.exr", images[name])
            frames.append(
                {
                    "file_path": f"{split}/{name}.exr",
                    "split": split,
                    "transform_matrix": pose.tolist(),
                }
            )
            i += 1
    doc = {
        "camera_angle_x": 0.7,
        "w": w,
        "h": h,
        "stokes_frame": "mitsuba_camera",
        "channels": ["R", "G", "B"],
        "scene_bbox": [[-1, -1, 0], [1, 1, 2]],
        "frames": frames,
    }
    (root / "transforms.json").write_text(json.dumps(doc))
    return images


def test_ours_layout(tmp_path):
    images = _write_ours(tmp_path)
    ds = load_dataset(tmp_path)
    assert ds.channels == ["R", "G", "B"]
    assert {k: len(v) for k, v in ds.splits.items()} == {"train": 3, "test": 2}
    torch.testing.assert_close(
        ds.scene_bbox, torch.tensor([[-1.0, -1, 0], [1, 1, 2]], dtype=torch.float64)
    )
    for view in ds.splits["train"] + ds.splits["test"]:
        np.testing.assert_array_equal(view.stokes.numpy(), images[view.name])
        assert (view.width, view.height) == (8, 6)
    assert ds.meta["stokes_frame"] == "mitsuba_camera"
    # the path of transforms.json works too
    assert len(load_dataset(tmp_path / "transforms.json").splits["test"]) == 2


def test_split_rays_is_view_major_and_row_major(tmp_path):
    images = _write_ours(tmp_path)
    ds = load_dataset(tmp_path)
    bundle = split_rays(ds, "train")
    h, w = 6, 8
    assert len(bundle) == 3 * h * w
    assert bundle.stokes.shape == (3 * h * w, 3, 4)
    v, row, col = 1, 4, 5
    i = v * h * w + row * w + col
    view = ds.splits["train"][v]
    np.testing.assert_array_equal(bundle.stokes[i].numpy(), images[view.name][row, col])
    single = view_rays(view)
    torch.testing.assert_close(bundle.directions[i], single.directions[row * w + col])
    torch.testing.assert_close(bundle.origins[i], view.c2w[:3, 3].float())
    with pytest.raises(ValueError, match="val"):
        split_rays(ds, "val")


def test_ray_conventions():
    """Row 0 at the top, column 0 at the left, pixel centres, OpenGL pose, Mitsuba frames."""
    c2w = torch.tensor(look_at([3.0, -2.0, 1.5], [0.0, 0.5, 1.0]))
    h, w, fov = 5, 9, 0.8
    view = View("v", c2w, w, h, fov)
    rays = view_rays(view, torch.float64)
    d = rays.directions.reshape(h, w, 3)
    cam = d @ c2w[:3, :3]  # world -> camera coordinates (right, up, back)
    # pinhole projection of each direction lands on its pixel centre
    fx = 0.5 * w / math.tan(0.5 * fov)
    u = fx * cam[..., 0] / -cam[..., 2] + 0.5 * w
    v = -fx * cam[..., 1] / -cam[..., 2] + 0.5 * h
    cols, rows = torch.meshgrid(
        torch.arange(w, dtype=torch.float64), torch.arange(h, dtype=torch.float64), indexing="xy"
    )
    torch.testing.assert_close(u, cols + 0.5, rtol=0, atol=1e-9)
    torch.testing.assert_close(v, rows + 0.5, rtol=0, atol=1e-9)
    assert bool((cam[0, :, 1] > 0).all()) and bool((cam[-1, :, 1] < 0).all())  # top is up
    torch.testing.assert_close(
        torch.linalg.vector_norm(d, dim=-1), torch.ones(h, w, dtype=torch.float64)
    )
    # camera frames: z = -d, x = normalize(d x up), the nesp_s2l2.frames convention
    up = c2w[:3, 1]
    expected = camera_frame(rays.directions, up.expand_as(rays.directions))
    torch.testing.assert_close(rays.camera_frames, expected)
    torch.testing.assert_close(rays.camera_frames[..., 2], -rays.directions)
    assert rays.stokes is None
    torch.testing.assert_close(rays.origins, c2w[:3, 3].expand(h * w, 3))


def test_pixel_directions_rejects_bad_input():
    with pytest.raises(ValueError, match="fov_x"):
        pixel_directions(torch.eye(4), 4, 4, 4.0)
    with pytest.raises(ValueError, match="width"):
        pixel_directions(torch.eye(4), 0, 4, 1.0)
    with pytest.raises(ValueError, match="c2w"):
        pixel_directions(torch.eye(3), 4, 4, 1.0)


def _write_nespof(root, waves=None, h=4, w=6):
    """NeSpoF's synthetic layout: transforms_{split}.json, file_path './<split>/r_<i>' without
    extension, one-colour EXRs s0..s3 (+ A), optionally one folder per wavelength."""
    images = {}
    for split, n in (("train", 2), ("val", 1), ("test", 1)):
        frames = []
        for i, pose in enumerate(_poses(n)):
            rel = f"./{split}/r_{i}"
            folders = [root] if waves is None else [root / str(wl) for wl in waves]
            for j, folder in enumerate(folders):
                (folder / split).mkdir(parents=True, exist_ok=True)
                s = _stokes(h, w, 1, 100 * i + j + len(split))
                images[(split, i, j)] = s
                channels = {f"s{k}": s[:, :, 0, k] for k in range(4)}
                channels["A"] = np.ones((h, w), np.float32)
                write_exr_channels(folder / split / f"r_{i}.exr", channels)
            frames.append({"file_path": rel, "rotation": 0.1, "transform_matrix": pose.tolist()})
        doc = {"camera_angle_x": 0.69, "frames": frames}
        (root / f"transforms_{split}.json").write_text(json.dumps(doc))
    return images


def test_nespof_layout_one_colour(tmp_path):
    images = _write_nespof(tmp_path)
    ds = load_dataset(tmp_path)
    assert ds.meta["layout"] == "transforms_<split>.json"
    assert {k: len(v) for k, v in ds.splits.items()} == {"train": 2, "val": 1, "test": 1}
    assert ds.channels == ["mono"]
    view = ds.splits["train"][1]
    assert view.stokes.shape == (4, 6, 1, 4) and view.name == "r_1"
    np.testing.assert_array_equal(view.stokes.numpy(), images[("train", 1, 0)])
    assert ds.meta.get("scene_bbox_estimated") is True
    lo, hi = ds.scene_bbox
    assert bool((lo < torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)).all())
    assert bool((hi > torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)).all())
    bundle = split_rays(ds, "train")
    assert bundle.stokes.shape == (2 * 4 * 6, 1, 4)
    assert load_dataset(tmp_path, channels=["mono"]).channels == ["mono"]


def test_nespof_layout_wavelength_folders(tmp_path):
    images = _write_nespof(tmp_path, waves=[450, 550, 650])
    ds = load_dataset(tmp_path)
    assert ds.channels == ["450", "550", "650"]
    view = ds.splits["test"][0]
    assert view.stokes.shape == (4, 6, 3, 4)
    for j in range(3):
        np.testing.assert_array_equal(view.stokes[:, :, j].numpy(), images[("test", 0, j)][:, :, 0])
    only = load_dataset(tmp_path, channels=["550"])
    np.testing.assert_array_equal(
        only.splits["test"][0].stokes[:, :, 0].numpy(), images[("test", 0, 1)][:, :, 0]
    )


def test_wavelength_folders_give_the_bands_in_nm(tmp_path):
    _write_nespof(tmp_path, waves=[450, 550, 650])
    assert load_dataset(tmp_path).wavelengths_nm == [450.0, 550.0, 650.0]
    assert load_dataset(tmp_path, channels=["650", "450"]).wavelengths_nm == [650.0, 450.0]
    # band metadata that names the folders loads; one that does not is an error naming both
    for split in ("train", "val", "test"):
        path = tmp_path / f"transforms_{split}.json"
        doc = json.loads(path.read_text())
        doc["spectral"] = {"bands_nm": [450, 550, 650], "bandwidth_nm": 10}
        path.write_text(json.dumps(doc))
    assert load_dataset(tmp_path).wavelengths_nm == [450.0, 550.0, 650.0]
    for split in ("train", "val", "test"):
        path = tmp_path / f"transforms_{split}.json"
        doc = json.loads(path.read_text())
        doc["spectral"]["bands_nm"] = [450, 560, 650]
        path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"bands_nm \[450.0, 560.0, 650.0\] does not match"):
        load_dataset(tmp_path)


def test_wavelength_folders_in_mixed_units_are_refused(tmp_path):
    _write_nespof(tmp_path, waves=[450, 550])
    (tmp_path / "0.65").mkdir()
    with pytest.raises(ValueError, match=r"wavelength folders\[0\] = 0.65: mixes units") as info:
        load_dataset(tmp_path)
    assert "micrometres" in str(info.value)
    rgb = _write_nespof(tmp_path / "rgb")
    assert rgb and load_dataset(tmp_path / "rgb").wavelengths_nm is None


def test_loader_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_dataset(tmp_path / "absent")
    with pytest.raises(FileNotFoundError, match="transforms"):
        load_dataset(tmp_path)
    (tmp_path / "transforms.json").write_text("{not json")
    with pytest.raises(ValueError, match="malformed JSON"):
        load_dataset(tmp_path)
    doc = {"camera_angle_x": 0.5, "stokes_frame": "duff", "frames": []}
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="stokes_frame"):
        load_dataset(tmp_path)
    doc = {
        "camera_angle_x": 0.5,
        "frames": [{"file_path": "x/y", "transform_matrix": np.eye(4).tolist()}],
    }
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    with pytest.raises(FileNotFoundError, match="x/y"):
        load_dataset(tmp_path)
    write_stokes_exr(tmp_path / "y.exr", np.ones((3, 3, 3, 4), np.float32))
    doc["frames"][0]["file_path"] = "y"
    doc["w"], doc["h"] = 4, 3
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="3x3 pixels"):
        load_dataset(tmp_path)


@pytest.mark.slow
def test_loader_io_and_viz_import_without_mitsuba():
    """The package side of datasets never imports Mitsuba (everything Mitsuba is data_gen/)."""
    import subprocess
    import sys

    code = (
        "import sys, nesp_s2l2.data, nesp_s2l2.io, nesp_s2l2.viz; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('mitsuba', 'drjit', 'data_gen')]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
