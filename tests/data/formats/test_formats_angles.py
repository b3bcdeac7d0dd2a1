"""The ``angles`` format (folders of per-polarizer-angle images, PIR-VPR's real captures):
partially polarized light of a known AoLP and DoLP seen by rolled cameras, written by these
tests as a camera behind a polarizer records it (Malus's law, sRGB-coded 8/16-bit PNG, a power
curve, linear floats; angles counted towards image up or down), and fitted back; PIR-VPR's
closed form; cameras from IDR, transforms.json and COLMAP; splits, downscale, masks, the
capture's own AoLP maps (``params/AoLP/``); the one-line errors."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import imageio.v3 as iio
import numpy as np
import pytest
import torch

from nesp_s2l2.cli.export import main
from nesp_s2l2.data import load_dataset, view_rays
from nesp_s2l2.data.formats import detect_format, export_dataset
from nesp_s2l2.data.formats.common import write_png16
from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.io.exr import write_exr_channels

ANGLES4 = (0, 45, 90, 135)
COLOURS = np.array([1.0, 0.7, 0.4])  # R, G, B scale of the light
DOLP = 0.6


def _srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1's forward curve (the camera's tone curve these tests apply)."""
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)


def _truth(scene: SimpleNamespace) -> np.ndarray:
    """(H, W, 3, 3) s0, s1, s2 per colour in Mitsuba's camera frame of each pixel (x =
    normalize(d × up), y = z × x, z = −d): s0 a ramp in [0.3, 1.2], DoLP 0.6, the E-field of the
    scene's polarizer."""
    x = np.cross(scene.d, scene.up)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(-scene.d, x)
    aolp = np.arctan2((scene.e * y).sum(-1), (scene.e * x).sum(-1))
    n = scene.size
    rows, cols = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    s0 = 0.3 + 0.9 * (rows + 2 * cols) / (3 * (n - 1))
    lin = np.stack([s0, s0 * DOLP * np.cos(2 * aolp), s0 * DOLP * np.sin(2 * aolp)], axis=-1)
    return lin[:, :, None, :] * COLOURS[None, None, :, None]


def _malus(stokes: np.ndarray, theta_deg: float) -> np.ndarray:
    """(H, W, C): what a pixel behind a polarizer at θ (from image right towards up) records."""
    t = math.radians(theta_deg)
    return 0.5 * (
        stokes[..., 0] + stokes[..., 1] * math.cos(2 * t) + stokes[..., 2] * math.sin(2 * t)
    )


def _write_image(stem: Path, linear: np.ndarray, encoding: str) -> None:
    """``linear`` (H, W, C) as the camera would store it: ``stem`` + the encoding's suffix."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    if encoding == "npy":
        np.save(stem.with_suffix(".npy"), linear.astype(np.float32))
    elif encoding == "exr":
        write_exr_channels(
            stem.with_suffix(".exr"), {c: linear[..., i] for i, c in enumerate("RGB")}
        )
    elif encoding == "png8":
        code = np.round(_srgb_encode(linear) * 255).astype(np.uint8)
        iio.imwrite(stem.with_suffix(".png"), code)
    elif encoding == "png16":
        write_png16(
            stem.with_suffix(".png"), np.round(_srgb_encode(linear) * 65535).astype(np.uint16)
        )
    elif encoding == "gamma16":  # a power-law camera (γ = 1.8), stored as 16-bit TIFF
        code = np.round(np.clip(linear, 0, 1) ** (1 / 1.8) * 65535).astype(np.uint16)
        cv2 = pytest.importorskip("cv2", reason="needs the [dofp] extra (OpenCV)")
        cv2.imwrite(str(stem.with_suffix(".tif")), code[..., ::-1])
    else:
        raise ValueError(encoding)


def _write_folder(
    root: Path,
    scenes: list[SimpleNamespace],
    tools: SimpleNamespace,
    *,
    angles: tuple[float, ...] = ANGLES4,
    encoding: str = "npy",
    sense: str = "up",
    layout: str = "folders",
    cameras: str = "idr",
    stokes: list[np.ndarray] | None = None,
) -> list[np.ndarray]:
    """An angles folder of views 000, 001, …; the true Stokes (H, W, C, 3) of each view. A
    file's angle θ counts towards image ``sense``: the sensor polarizer is at θ (up) or −θ."""
    truths = stokes or [_truth(s) for s in scenes]
    for i, truth in enumerate(truths):
        for angle in angles:
            sensor = angle if sense == "up" else -angle
            rel = f"I-{angle:02d}/{i:03d}" if layout == "folders" else f"{i:03d}_{angle}"
            _write_image(root / rel, _malus(truth, sensor), encoding)
    if cameras == "idr":
        mats = {f"world_mat_{i}": tools.world_mat(s) for i, s in enumerate(scenes)}
        mats.update({f"scale_mat_{i}": np.eye(4) for i in range(len(scenes))})
        np.savez(root / "cameras_new.npz", **mats)
    elif cameras == "transforms":
        s = scenes[0]
        frames = [
            {"file_path": f"images/{i:03d}.png", "transform_matrix": sc.c2w.tolist()}
            for i, sc in enumerate(scenes)
        ]
        doc = {"fl_x": s.fx, "fl_y": s.fx, "cx": s.cx, "cy": s.cy, "frames": frames}
        (root / "transforms.json").write_text(json.dumps(doc))
    return truths


def _pairs(data, back) -> list:
    """(view, its copy) split by split (a writer may rename the views, never reorder a split)."""
    assert list(back.splits) == list(data.splits)
    return [p for k, v in data.splits.items() for p in zip(v, back.splits[k], strict=True)]


def cv2_read(path: Path) -> np.ndarray:
    """A 16-bit colour PNG as R, G, B (OpenCV reads B, G, R)."""
    cv2 = pytest.importorskip("cv2", reason="needs the [dofp] extra (OpenCV)")
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., ::-1].copy()


def _one_line(info: pytest.ExceptionInfo) -> str:
    text = str(info.value)
    assert "\n" not in text, text
    return text


def _views(dataset):
    """Every view, in name order (the splits hold 000, 008, … as test)."""
    return sorted((v for views in dataset.splits.values() for v in views), key=lambda v: v.name)


@pytest.mark.parametrize("sense", ["up", "down"])
@pytest.mark.parametrize(
    ("encoding", "response", "atol"),
    [
        ("png8", "srgb", 0.012),
        ("png16", "srgb", 2e-4),
        ("npy", "srgb", 2e-6),
        ("exr", "linear", 2e-6),
    ],
)
def test_rolled_cameras_see_the_known_aolp_and_dolp(
    tmp_path, scene_tools, sense, encoding, response, atol
):
    """A camera rolled by ψ about its axis sees the polarizer's E-field turned by −ψ: the
    AoLP at the image centre is −ψ (and the rest of the image the exact per-pixel AoLP), the
    DoLP 0.6 and s0 the ramp, to the files' quantization, in both angle senses."""
    scenes = [scene_tools.camera_scene(roll) for roll in (30.0, -30.0)]
    truths = _write_folder(tmp_path, scenes, scene_tools, encoding=encoding, sense=sense)
    assert detect_format(tmp_path) == "angles"
    data = load_dataset(tmp_path, format="angles", response=response, angle_sense=sense)
    assert data.channels == ["R", "G", "B"] and data.meta["angles_deg"] == [0, 45, 90, 135]
    views = _views(data)
    for view, truth, scene, roll in zip(views, truths, scenes, (30.0, -30.0), strict=True):
        s = view.stokes.double().numpy()
        np.testing.assert_allclose(s[..., :3], truth, atol=atol, rtol=0)
        assert not s[..., 3].any() and not view.mask[..., 3].any() and view.mask[..., :3].all()
        aolp = 0.5 * np.arctan2(s[:, :, 0, 2], s[:, :, 0, 1])
        centre = aolp[7:9, 7:9].mean()
        assert abs(centre - math.radians(-roll)) < math.radians(0.5 if encoding == "png8" else 0.05)
        dolp = np.hypot(s[..., 1], s[..., 2]) / s[..., 0]
        assert np.abs(dolp - DOLP).max() < (0.03 if encoding == "png8" else 1e-3)
        np.testing.assert_allclose(view.c2w.numpy(), scene.c2w, atol=1e-9)
    # the data decide the sense: the other reading mirrors the AoLP (s2 → −s2)
    other = "down" if sense == "up" else "up"
    wrong = _views(load_dataset(tmp_path, format="angles", response=response, angle_sense=other))
    s = wrong[0].stokes.double().numpy()
    np.testing.assert_allclose(s[..., 2], -truths[0][..., 2], atol=atol, rtol=0)
    assert np.abs(s[..., 2] - truths[0][..., 2]).max() > 0.3


def test_each_response_is_inverted_once(tmp_path, scene_tools):
    """sRGB-coded files read as linear, or a power curve read as sRGB, miss s0 by far more than
    the quantization; gamma:1.8 on 1.8-coded TIFFs recovers it."""
    scenes = [scene_tools.camera_scene(30.0)]
    truth = _write_folder(tmp_path / "g", scenes, scene_tools, encoding="gamma16")[0]
    view = _views(load_dataset(tmp_path / "g", response="gamma:1.8"))[0]
    np.testing.assert_allclose(view.stokes[..., :3].double().numpy(), truth, atol=2e-4, rtol=0)
    wrong = _views(load_dataset(tmp_path / "g"))[0]  # srgb
    assert np.abs(wrong.stokes[..., 0].double().numpy() - truth[..., 0]).max() > 0.05
    _write_folder(tmp_path / "s", scenes, scene_tools, encoding="png16")
    linear = _views(load_dataset(tmp_path / "s", response="linear"))[0]
    assert np.abs(linear.stokes[..., 0].double().numpy() - truth[..., 0]).max() > 0.2


def test_three_angles_fit_the_same_stokes(tmp_path, scene_tools):
    scenes = [scene_tools.camera_scene(30.0)]
    truth = _write_folder(tmp_path, scenes, scene_tools, angles=(0, 60, 120))[0]
    data = load_dataset(tmp_path)
    assert data.meta["angles_deg"] == [0, 60, 120]
    np.testing.assert_allclose(_views(data)[0].stokes[..., :3].numpy(), truth, atol=2e-6, rtol=0)


def test_four_angle_fit_is_pir_vprs_closed_form(tmp_path, scene_tools):
    """On intensities that no Stokes vector explains (so that the fit matters), the
    least-squares fit at 0/45/90/135 is PIR-VPR's s0 = ΣI/2, s1 = I0 − I90, s2 = I45 − I135;
    at five angles it is not."""
    rng = np.random.default_rng(3)
    images = {a: rng.uniform(0.05, 0.95, (16, 16, 3)).astype(np.float32) for a in ANGLES4}
    for a, image in images.items():
        _write_image(tmp_path / f"I-{a:02d}" / "000", image, "npy")
    np.savez(
        tmp_path / "cameras.npz", world_mat_0=scene_tools.world_mat(scene_tools.camera_scene())
    )
    s = _views(load_dataset(tmp_path))[0].stokes.double().numpy()
    i0, i45, i90, i135 = (images[a].astype(np.float64) for a in ANGLES4)
    np.testing.assert_allclose(s[..., 0], (i0 + i45 + i90 + i135) / 2, atol=1e-6, rtol=0)
    np.testing.assert_allclose(s[..., 1], i0 - i90, atol=1e-6, rtol=0)
    np.testing.assert_allclose(s[..., 2], i45 - i135, atol=1e-6, rtol=0)
    _write_image(tmp_path / "I-30" / "000", images[0], "npy")  # a fifth angle changes the fit
    s5 = _views(load_dataset(tmp_path))[0].stokes.double().numpy()
    assert np.abs(s5[..., :3] - s[..., :3]).max() > 0.05


def test_flat_names_and_transforms_json_are_angles_not_ours(tmp_path, scene_tools):
    scenes = [scene_tools.camera_scene(0.0), scene_tools.camera_scene(30.0, world_up="y")]
    truths = _write_folder(tmp_path, scenes, scene_tools, layout="flat", cameras="transforms")
    assert detect_format(tmp_path) == "angles"
    data = load_dataset(tmp_path)
    assert data.meta["layout"] == "<view>_<angle>" and data.meta["cameras"] == "transforms.json"
    for view, truth, scene in zip(_views(data), truths, scenes, strict=True):
        np.testing.assert_allclose(view.stokes[..., :3].numpy(), truth, atol=2e-6, rtol=0)
        np.testing.assert_allclose(view.c2w.numpy(), scene.c2w, atol=1e-12)
        assert view.intrinsics.fl_x == pytest.approx(scene.fx)


def test_detection_needs_images_per_angle_and_cameras(tmp_path, scene_tools):
    _write_folder(tmp_path, [scene_tools.camera_scene()], scene_tools, cameras="none")
    with pytest.raises(FileNotFoundError):
        detect_format(tmp_path)
    (tmp_path / "transforms.json").write_text(json.dumps({"frames": []}))
    assert detect_format(tmp_path) == "angles"


def test_holdout_options(tmp_path, scene_tools):
    scenes = [scene_tools.camera_scene(r) for r in np.linspace(-40, 40, 10)]
    _write_folder(tmp_path, scenes, scene_tools)
    names = lambda d, split: [v.name for v in d.splits.get(split, [])]  # noqa: E731
    default = load_dataset(tmp_path, load_images=False)
    assert names(default, "test") == ["000", "008"] and len(names(default, "train")) == 8
    every4 = load_dataset(tmp_path, holdout_every=4, load_images=False)
    assert names(every4, "test") == ["000", "004", "008"]
    assert names(load_dataset(tmp_path, holdout_every=0, load_images=False), "test") == []
    named = load_dataset(tmp_path, holdout="003, 007", holdout_every=4, load_images=False)
    assert names(named, "test") == ["003", "007"]
    assert names(named, "train") == [f"{i:03d}" for i in range(10) if i not in (3, 7)]
    with pytest.raises(ValueError) as info:
        load_dataset(tmp_path, holdout="003,042")
    assert "holdout names views ['042']" in _one_line(info)


def test_downscale_box_filters_linear_values_and_scales_k(tmp_path, scene_tools):
    """2 × 2 blocks of sRGB codes whose linear values are 0.05 and 0.6: the block's s0 is the
    linear mean (a filter on the codes would give 0.236), K halves, and the rays through the
    coarse pixel centres are the mean of the fine pixels' rays; a block is object where at
    least half of it is, and unobserved where one of its pixels is saturated."""
    scene = scene_tools.camera_scene(30.0)
    truth = _truth(scene)
    checker = np.where(
        (np.add.outer(np.arange(16), np.arange(16)) % 2)[:, :, None, None], 0.6, 0.05
    )
    stokes = truth / truth[..., :1] * checker  # s0 = the checker, DoLP 0.6, the same AoLP
    _write_folder(tmp_path, [scene], scene_tools, encoding="png16", stokes=[stokes])
    full = _views(load_dataset(tmp_path))[0]
    half = _views(load_dataset(tmp_path, downscale=2))[0]
    assert (half.width, half.height) == (8, 8) and half.stokes.shape == (8, 8, 3, 4)
    expected = stokes[..., :3].reshape(8, 2, 8, 2, 3, 3).mean(axis=(1, 3))
    np.testing.assert_allclose(half.stokes[..., :3].double().numpy(), expected, atol=3e-4, rtol=0)
    assert abs(float(half.stokes[..., 0].mean()) - 0.325) < 1e-3
    k, k2 = full.intrinsics, half.intrinsics
    assert (k2.fl_x, k2.fl_y, k2.cx, k2.cy) == pytest.approx(
        (k.fl_x / 2, k.fl_y / 2, k.cx / 2, k.cy / 2)
    )
    fine = view_rays(full, torch.float64).directions.reshape(8, 2, 8, 2, 3).mean(dim=(1, 3))
    coarse = view_rays(half, torch.float64).directions.reshape(8, 8, 3)
    torch.testing.assert_close(coarse, fine / fine.norm(dim=-1, keepdim=True), atol=1e-5, rtol=0)
    obj = np.zeros((16, 16), bool)
    obj[2:10, 4:12] = True  # whole blocks (1..4, 2..5) ...
    obj[2:10:2, 4:12:2] = False  # ... each missing its top-left pixel: 3 of 4 object
    obj[12, 12] = True  # block (6, 6): 1 of 4
    (tmp_path / "masks").mkdir()
    iio.imwrite(tmp_path / "masks" / "000.png", np.where(obj, 255, 0).astype(np.uint8))
    code = cv2_read(tmp_path / "I-45" / "000.png")
    code[5, 6, 1] = 65535  # saturated: block (2, 3), green
    write_png16(tmp_path / "I-45" / "000.png", code)
    half = _views(load_dataset(tmp_path, downscale=2, mask_background=True))[0]
    block = np.zeros((8, 8), bool)
    block[1:5, 2:6] = True
    np.testing.assert_array_equal(half.object_mask.numpy(), block)
    observed = np.repeat(block[:, :, None], 3, axis=2)
    observed[2, 3, 1] = False
    np.testing.assert_array_equal(half.mask[..., 0].numpy(), observed)


def test_masks_saturation_and_mask_background(tmp_path, scene_tools):
    """``masks/NNN_pseudo.png`` (PIR-VPR's RGB 0/255 masks) → View.object_mask; with
    ``mask_background`` the background is unobserved; a saturated code (255) at any angle
    leaves that colour of that pixel unobserved."""
    scenes = [scene_tools.camera_scene(0.0), scene_tools.camera_scene(30.0)]
    _write_folder(tmp_path, scenes, scene_tools, encoding="png8")
    obj = np.zeros((16, 16), bool)
    obj[4:12, 3:10] = True
    (tmp_path / "masks").mkdir()
    for i in range(2):
        iio.imwrite(
            tmp_path / "masks" / f"{i:03d}_pseudo.png",
            np.repeat(obj[:, :, None] * 255, 3, 2).astype(np.uint8),
        )
    code = iio.imread(tmp_path / "I-45" / "001.png")
    code[2, 5, 1] = 255
    iio.imwrite(tmp_path / "I-45" / "001.png", code)
    views = _views(load_dataset(tmp_path))
    for v in views:
        assert torch.equal(v.object_mask, torch.from_numpy(obj))
    unobserved = ~views[1].mask[..., :3].all(-1)
    assert unobserved.sum() == 1 and bool(unobserved[2, 5, 1])
    assert views[0].mask[..., :3].all()
    masked = _views(load_dataset(tmp_path, mask_background=True))
    torch.testing.assert_close(masked[0].mask[..., 0, 0], torch.from_numpy(obj))
    assert not masked[0].mask[..., 3].any()
    (tmp_path / "masks" / "001_pseudo.png").unlink()
    with pytest.raises(FileNotFoundError) as info:
        load_dataset(tmp_path)
    assert _one_line(info).startswith(f"{tmp_path / 'masks' / '001'}.png: no mask for view '001'")


def test_round_trip_through_our_writers(tmp_path, scene_tools):
    """An angles folder → our layout (nesp-export --format nesp, the default reading), and →
    the angles layout again (read with a named holdout and the background masked): the same
    Stokes, masks (the unobserved background, the object masks), rays and splits."""
    scenes = [scene_tools.camera_scene(r) for r in (0.0, 20.0, -20.0)]
    src = tmp_path / "a"
    _write_folder(src, scenes, scene_tools)
    (src / "masks").mkdir()
    obj = np.zeros((16, 16), bool)
    obj[:, :10] = True
    for i in range(3):
        iio.imwrite(src / "masks" / f"{i:03d}.png", np.where(obj, 255, 0).astype(np.uint8))
    assert main(["--format", "nesp", "--in", str(src), "--out", str(tmp_path / "nesp")]) == 0
    assert detect_format(tmp_path / "nesp") == "nesp"
    data = load_dataset(src, holdout="001", mask_background=True)
    (tmp_path / "angles").mkdir()
    export_dataset(data, "angles", tmp_path / "angles")
    assert detect_format(tmp_path / "angles") == "angles"
    again = load_dataset(tmp_path / "angles", normalize=False, mask_background=True)
    for original, back in ((load_dataset(src), load_dataset(tmp_path / "nesp")), (data, again)):
        assert [len(v) for v in back.splits.values()] == [2, 1]
        for a, b in _pairs(original, back):
            assert torch.equal(b.mask, a.mask)  # the angles writer stores unobserved as NaN
            torch.testing.assert_close(b.stokes[b.mask], a.stokes[a.mask], atol=2e-6, rtol=0)
            ra, rb = view_rays(a, torch.float64), view_rays(b, torch.float64)
            torch.testing.assert_close(rb.origins, ra.origins, atol=1e-9, rtol=0)
            torch.testing.assert_close(rb.camera_frames, ra.camera_frames, atol=1e-9, rtol=0)
    assert [v.name for v in data.splits["test"]] == ["001"]
    for v in _views(again):
        assert torch.equal(v.object_mask, torch.from_numpy(obj))
        assert not v.mask[:, 10:].any() and v.mask[:, :10, :, :3].all()


def test_an_analytic_scene_exports_to_angles_and_back(tmp_path):
    """Our analytic scene (every view, s3 dropped) → angles layout → read back in its world."""
    data = analytic_scene(size=12, train_azimuths=4)
    export_dataset(data, "angles", tmp_path)
    back = load_dataset(tmp_path, normalize=False)
    assert {k: len(v) for k, v in back.splits.items()} == {
        k: len(v) for k, v in data.splits.items()
    }
    for a, b in _pairs(data, back):
        torch.testing.assert_close(b.stokes[..., :3], a.stokes[..., :3], atol=2e-6, rtol=0)
        torch.testing.assert_close(view_rays(b).origins, view_rays(a).origins, atol=1e-5, rtol=0)


def test_bad_input_is_one_line_naming_the_file(tmp_path, scene_tools):
    scenes = [scene_tools.camera_scene(r) for r in (0.0, 30.0)]
    root = tmp_path / "a"
    _write_folder(root, scenes, scene_tools)
    cams = dict(np.load(root / "cameras_new.npz"))

    (root / "I-90" / "001.npy").unlink()
    with pytest.raises(FileNotFoundError) as info:
        load_dataset(root)
    assert _one_line(info).startswith(f"{root / 'I-90' / '001.npy'}: missing: view '001' has no")
    _write_image(root / "I-90" / "001", np.zeros((16, 15, 3)), "npy")
    with pytest.raises(ValueError) as info:
        load_dataset(root)
    assert (
        _one_line(info) == f"{root / 'I-90' / '001.npy'}: image is 15x16 pixels, the folder's 16x16"
    )
    _write_image(root / "I-90" / "001", np.zeros((16, 16, 3)), "npy")

    np.savez(root / "cameras_new.npz", world_mat_0=cams["world_mat_0"])
    with pytest.raises(ValueError) as info:
        load_dataset(root)
    assert _one_line(info).startswith(
        f"{root / 'cameras_new.npz'}: 1 cameras (world_mat_*) for 2 views"
    )
    bad = cams["world_mat_1"].copy()
    bad[1, 2] = np.nan
    np.savez(root / "cameras_new.npz", **{**cams, "world_mat_1": bad})
    with pytest.raises(ValueError) as info:
        load_dataset(root)
    assert (
        _one_line(info) == f"{root / 'cameras_new.npz'}: key 'world_mat_1' holds non-finite values"
    )

    flat = tmp_path / "flat"
    _write_folder(flat, scenes, scene_tools, layout="flat", cameras="transforms")
    doc = json.loads((flat / "transforms.json").read_text())
    doc["frames"] = doc["frames"][:1]
    (flat / "transforms.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError) as info:
        load_dataset(flat)
    assert _one_line(info).startswith(f"{flat / 'transforms.json'}: no frame for view '001'")

    two = tmp_path / "two"
    _write_folder(two, scenes, scene_tools, angles=(0, 90, 180))
    with pytest.raises(ValueError) as info:
        load_dataset(two)
    assert "needs at least 3 angles distinct modulo 180°, got 2" in _one_line(info)
    with pytest.raises(ValueError) as info:
        load_dataset(root, downscale=17)
    assert _one_line(info).endswith("downscale 17 is more than the image's 16x16 pixels")
    for option, value in (("response", "gama:2"), ("response", "gamma:-1"), ("angle_sense", "cw")):
        with pytest.raises(ValueError) as info:
            load_dataset(two, **{option: value})
        assert _one_line(info).startswith(f"format 'angles': option {option} = {value!r}")


@pytest.mark.slow
def test_cameras_from_a_colmap_model(tmp_path, scene_tools):
    """A COLMAP text model (quaternion and translation of cam_from_world, PINHOLE) of rolled
    cameras: the views get the scenes' poses and intrinsics."""
    pytest.importorskip("pycolmap", reason="needs the [capture] extra (pycolmap)")
    from scipy.spatial.transform import Rotation

    scenes = [scene_tools.camera_scene(0.0), scene_tools.camera_scene(30.0, world_up="y")]
    truths = _write_folder(tmp_path, scenes, scene_tools, cameras="none")
    model = tmp_path / "sparse" / "0"
    model.mkdir(parents=True)
    s = scenes[0]
    (model / "cameras.txt").write_text(f"1 PINHOLE 16 16 {s.fx} {s.fx} {s.cx} {s.cy}\n")
    lines = []
    for i, scene in enumerate(scenes):
        c2w_cv = scene.c2w @ np.diag([1.0, -1.0, -1.0, 1.0])
        rot = c2w_cv[:3, :3].T
        t = -rot @ c2w_cv[:3, 3]
        qx, qy, qz, qw = Rotation.from_matrix(rot).as_quat()
        lines += [f"{i + 1} {qw} {qx} {qy} {qz} {t[0]} {t[1]} {t[2]} 1 I-sum/{i:03d}.png", ""]
    (model / "images.txt").write_text("\n".join(lines) + "\n")
    (model / "points3D.txt").write_text("")
    data = load_dataset(tmp_path)
    assert data.meta["cameras"] == "sparse/0"
    for view, scene, truth in zip(_views(data), scenes, truths, strict=True):
        np.testing.assert_allclose(view.c2w.numpy(), scene.c2w, atol=1e-9)
        assert view.intrinsics.cx == pytest.approx(scene.cx)
        np.testing.assert_allclose(view.stokes[..., :3].numpy(), truth, atol=2e-6, rtol=0)


def _write_aolp_maps(root: Path, count: int, suffix: str = ".png") -> list[np.ndarray]:
    """``params/AoLP/NNN<suffix>`` as PIR-VPR's captures hold them: ½ atan2(I45 − I135,
    I0 − I90) modulo π of the written files themselves (the colours summed; they share one
    AoLP), in the files' own angle sense, stored as code = round(AoLP / π · 255); the codes."""
    codes = []
    for i in range(count):
        image = {a: np.load(root / f"I-{a:02d}" / f"{i:03d}.npy").sum(-1) for a in ANGLES4}
        angle = np.mod(0.5 * np.arctan2(image[45] - image[135], image[0] - image[90]), np.pi)
        code = np.round(angle / np.pi * 255).astype(np.uint8)
        (root / "params" / "AoLP").mkdir(parents=True, exist_ok=True)
        iio.imwrite(root / "params" / "AoLP" / f"{i:03d}{suffix}", code)
        codes.append(code)
    return codes


@pytest.mark.parametrize("sense", ["up", "down"])
def test_reference_aolp_maps_are_the_aolp_in_our_frame(tmp_path, scene_tools, sense):
    """Maps written from the files by PIR-VPR's formula, in the files' angle sense: read in that
    sense they are the true AoLP of our camera frame (to the 8-bit step, 0.35°) and of the read
    Stokes; read in the other sense they are mirrored ((π − a) mod π) and far from it."""
    scenes = [scene_tools.camera_scene(roll) for roll in (30.0, -30.0)]
    truths = _write_folder(tmp_path, scenes, scene_tools, sense=sense)
    assert all(v.reference_aolp is None for v in _views(load_dataset(tmp_path)))
    codes = _write_aolp_maps(tmp_path, 2)
    views = _views(load_dataset(tmp_path, angle_sense=sense))
    other = _views(load_dataset(tmp_path, angle_sense="down" if sense == "up" else "up"))
    step = math.radians(0.5 * 180 / 255) + 1e-6
    for view, wrong, truth, code in zip(views, other, truths, codes, strict=True):
        ref = view.reference_aolp
        assert ref.dtype == torch.float32 and ref.shape == (16, 16)
        assert float(ref.min()) >= 0.0 and float(ref.max()) < math.pi
        true = np.arctan2(truth[:, :, 0, 2], truth[:, :, 0, 1]) / 2  # our frame
        assert scene_tools.aolp_difference(ref.double().numpy(), true).max() < step
        s = view.stokes.double().numpy()
        read = np.arctan2(s[:, :, 0, 2], s[:, :, 0, 1]) / 2
        assert scene_tools.aolp_difference(ref.double().numpy(), read).max() < step
        mirrored = wrong.reference_aolp.double().numpy()
        np.testing.assert_allclose(
            mirrored, np.mod(np.pi - ref.double().numpy(), np.pi), atol=1e-6, rtol=0
        )
        assert scene_tools.aolp_difference(mirrored, true).min() > math.radians(40)
        expected = np.mod(code / 255 * np.pi * (1 if sense == "up" else -1), np.pi)
        np.testing.assert_allclose(ref.double().numpy(), expected, atol=1e-6, rtol=0)


def test_reference_aolp_downscale_averages_doubled_angles(tmp_path, scene_tools):
    """2 × 2 blocks of codes 1 and 254 (0.7° and 179.3°: one AoLP either side of 0°) average
    to 0°, not to the 90° of the raw angles; codes 10 and 20 to code 15's angle; read with
    ``down``, π minus that; a map that is not the images' size, a view without a map, a
    colour map: one-line errors naming the file; a JPEG map is found as PIR-VPR's are."""
    scenes = [scene_tools.camera_scene(0.0), scene_tools.camera_scene(20.0)]
    _write_folder(tmp_path, scenes, scene_tools)
    code = np.where(np.add.outer(np.arange(16), np.arange(16)) % 2 == 0, 1, 254).astype(np.uint8)
    code[:, 8:] = np.where(code[:, 8:] == 1, 10, 20)
    folder = tmp_path / "params" / "AoLP"
    folder.mkdir(parents=True)
    for i in range(2):
        iio.imwrite(folder / f"{i:03d}.png", code)
    for sense, sign in (("up", 1.0), ("down", -1.0)):
        ref = _views(load_dataset(tmp_path, downscale=2, angle_sense=sense))[0].reference_aolp
        assert ref.shape == (8, 8) and float(ref.min()) >= 0.0 and float(ref.max()) < math.pi
        got = ref.double().numpy()
        assert scene_tools.aolp_difference(got[:, :4], np.zeros((8, 4))).max() < 1e-6
        expected = np.full((8, 4), np.mod(sign * 15 / 255 * np.pi, np.pi))
        np.testing.assert_allclose(got[:, 4:], expected, atol=1e-6, rtol=0)

    iio.imwrite(folder / "001.png", code[:, :15])
    with pytest.raises(ValueError) as info:
        load_dataset(tmp_path)
    assert _one_line(info) == f"{folder / '001.png'}: AoLP map is 15x16 pixels, its images 16x16"
    (folder / "001.png").unlink()
    with pytest.raises(FileNotFoundError) as info:
        load_dataset(tmp_path)
    assert _one_line(info).startswith(f"{folder / '001'}.jpg: no map for view '001'")
    colour = np.stack([code, code, 255 - code], axis=-1)
    iio.imwrite(folder / "001.png", colour)
    with pytest.raises(ValueError) as info:
        load_dataset(tmp_path)
    assert _one_line(info).startswith(f"{folder / '001.png'}: AoLP map has colour")
    (folder / "001.png").unlink()
    iio.imwrite(folder / "001.jpg", np.full((16, 16), 100, np.uint8), quality=95)
    ref = _views(load_dataset(tmp_path))[1].reference_aolp
    np.testing.assert_allclose(ref.numpy(), 100 / 255 * np.pi, atol=np.pi / 255)
