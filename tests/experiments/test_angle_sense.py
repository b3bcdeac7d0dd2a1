"""The angle-sense cue (:mod:`nesp_s2l2.experiments.angle_sense`) on captures written here: a
horizontal plane seen by three cameras looking down (yawed, rolled, one with a wide field of
view), its light polarized across the plane of incidence (specular: AoLP ψ) in some views and
along it (diffuse: ψ + 90°) in others, DoLP 0.3, written as an ``angles`` folder whose
polarizer angles count towards image up or down; and the pieces on arrays."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from nesp_s2l2.data.types import Intrinsics
from nesp_s2l2.experiments import angle_sense
from nesp_s2l2.experiments.angle_sense import (
    ALTERNATIVES,
    PRIMARY,
    capture_angle_sense,
    incidence_angle,
    region_mask,
    statistic,
    view_sums,
    world_up,
)

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "angle_sense.py"
ANGLES = (0, 45, 90, 135)
WIDTH, HEIGHT = 40, 32
DOLP = 0.3
# (yaw°, pitch° down, roll°, horizontal field of view°, reflection)
CAMERAS = (
    (10.0, 35.0, 8.0, 60.0, "specular"),
    (130.0, 30.0, -12.0, 70.0, "diffuse"),
    (250.0, 40.0, 4.0, 55.0, "specular"),
)
N_UP = np.array([0.0, 0.0, 1.0])  # the plane z = 0 and the world up


def _camera(yaw: float, pitch: float, roll: float, fov: float) -> dict:
    """A camera 2.5 above the plane z = 0, 3 from the z axis, looking at it: its axes (right,
    up, forward), OpenGL c2w, focal length and every pixel's unit ray (numpy, no project code)."""
    yw, pt, rl = (math.radians(v) for v in (yaw, pitch, roll))
    forward = np.array([math.cos(pt) * math.cos(yw), math.cos(pt) * math.sin(yw), -math.sin(pt)])
    right0 = np.cross(forward, N_UP)
    right0 /= np.linalg.norm(right0)
    up0 = np.cross(right0, forward)
    right = math.cos(rl) * right0 + math.sin(rl) * up0
    up = -math.sin(rl) * right0 + math.cos(rl) * up0
    centre = np.array([-3.0 * math.cos(yw), -3.0 * math.sin(yw), 2.5])
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, up, -forward, centre
    fx = 0.5 * WIDTH / math.tan(math.radians(fov) / 2)
    cols, rows = np.meshgrid(np.arange(WIDTH) + 0.5, np.arange(HEIGHT) + 0.5)
    x, y = (cols - WIDTH / 2) / fx, (rows - HEIGHT / 2) / fx  # right, down
    d = x[..., None] * right - y[..., None] * up + forward
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return {"right": right, "up": up, "forward": forward, "c2w": c2w, "fx": fx, "d": d}


def _aolp(cam: dict, reflection: str, frame: str = "ray") -> np.ndarray:
    """(H, W) AoLP of light reflected by the plane: E along n × d (specular) or in the plane
    of incidence, d × (n × d) (diffuse); from x towards y of each pixel's Mitsuba camera frame
    (x = normalize(d × up_cam), y = −d × x: the reader's Stokes frame) or, ``frame="image"``,
    of the E-field's projection onto the sensor (the camera's right and up)."""
    d = cam["d"]
    s = np.cross(N_UP, d)
    e = s if reflection == "specular" else np.cross(d, s)
    if frame == "image":
        return np.arctan2(e @ cam["up"], e @ cam["right"])
    x = np.cross(d, cam["up"])
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(-d, x)
    return np.arctan2((e * y).sum(-1), (e * x).sum(-1))


def _world_mat(cam: dict) -> np.ndarray:
    """IDR world_mat = K [R | t] (OpenCV world-to-camera: x right, y down, z forward)."""
    K = np.eye(4)
    K[0, 0] = K[1, 1] = cam["fx"]
    K[0, 2], K[1, 2] = WIDTH / 2, HEIGHT / 2
    c2w_cv = np.eye(4)
    c2w_cv[:3, 0], c2w_cv[:3, 1], c2w_cv[:3, 2] = cam["right"], -cam["up"], cam["forward"]
    c2w_cv[:3, 3] = cam["c2w"][:3, 3]
    return K @ np.linalg.inv(c2w_cv)


def _write_capture(root: Path, sense: str, noise: float = 0.004, seed: int = 0) -> list[dict]:
    """An angles folder (I-<angle>/<view>.npy, cameras_new.npz, masks/<view>_pseudo.png: a
    'bottle' in the upper middle) whose files' angle θ counts towards image ``sense``: the
    sensor polarizer sits at θ (up) or −θ (down), θ in the reader's Stokes frame (each pixel's
    Mitsuba camera frame). Malus's law plus Gaussian noise."""
    rng = np.random.default_rng(seed)
    cams, mats = [], {}
    (root / "masks").mkdir(parents=True)
    for i, (yaw, pitch, roll, fov, reflection) in enumerate(CAMERAS):
        cam = _camera(yaw, pitch, roll, fov)
        alpha = _aolp(cam, reflection)
        s0 = np.full((HEIGHT, WIDTH), 0.5)
        s1, s2 = s0 * DOLP * np.cos(2 * alpha), s0 * DOLP * np.sin(2 * alpha)
        for angle in ANGLES:
            t = math.radians(angle if sense == "up" else -angle)
            image = 0.5 * (s0 + s1 * math.cos(2 * t) + s2 * math.sin(2 * t))
            image = image[..., None] * np.ones(3) + rng.normal(0, noise, (HEIGHT, WIDTH, 3))
            (root / f"I-{angle:02d}").mkdir(exist_ok=True)
            np.save(root / f"I-{angle:02d}" / f"{i:03d}.npy", image.astype(np.float32))
        mask = np.zeros((HEIGHT, WIDTH), np.uint8)
        mask[3 : HEIGHT // 2, WIDTH // 3 : 2 * WIDTH // 3] = 255
        iio.imwrite(root / "masks" / f"{i:03d}_pseudo.png", mask)
        mats[f"world_mat_{i}"], mats[f"scale_mat_{i}"] = _world_mat(cam), np.eye(4)
        cams.append({**cam, "alpha": alpha, "reflection": reflection})
    np.savez(root / "cameras_new.npz", **mats)
    return cams


def _run(root: Path, **kw) -> dict:
    out = capture_angle_sense(root, downscale=1, alternatives={}, bootstrap=300, block=1, **kw)
    return out["results"][0]


@pytest.mark.parametrize("sense", ["up", "down"])
def test_the_sense_the_capture_was_written_in_is_picked(tmp_path, sense):
    _write_capture(tmp_path, sense)
    result = _run(tmp_path)
    sign = 1.0 if sense == "up" else -1.0
    other = "down" if sense == "up" else "up"
    assert result["decision"] == sense
    pooled = result["pooled"]
    # every pixel of the rows below the 'bottle' (its last row is HEIGHT // 2 - 1), no other
    assert pooled["pixels"] == pooled["region_pixels"] == len(CAMERAS) * WIDTH * (HEIGHT // 2)
    assert sign * pooled["up"]["r"] > 0.9 and pooled[sense]["r"] == -pooled[other]["r"]
    assert pooled[sense]["agree"] > 0.85 and pooled[sense]["alignment"] > 0.95
    assert pooled[sense]["alignment"] > pooled[other]["alignment"] + 0.1
    assert 0.7 < pooled[sense]["slope"] < 1.3  # the AoLP tilts as ψ does
    # every view alone: the specular ones and the diffuse one (sin 4φ is blind to the 90°)
    assert [sign * v["r_up"] > 0.9 for v in result["per_view"]] == [True] * len(CAMERAS)
    assert pooled["psi_spread_deg"] > 2.0
    # the tilt across the image, left to right, follows ψ's (or mirrors it)
    profile = pooled["column_profile"]
    phi, psi = np.array(profile["phi_deg"]), np.array(profile["psi_deg"])
    assert psi[0] > 1.0 and psi[-1] < -1.0
    assert (np.sign(phi) == sign * np.sign(psi)).all()
    # ψ on the sensor plane tells the same
    assert _run(tmp_path, primary={"frame": "image"})["decision"] == sense


@pytest.mark.parametrize("sense", ["up", "down"])
def test_the_mutant_with_psi_negated_picks_the_other_sense(tmp_path, monkeypatch, sense):
    _write_capture(tmp_path, sense)
    real = angle_sense.incidence_angle

    def mirrored(*args, **kwargs):
        psi, valid = real(*args, **kwargs)
        return -psi, valid

    monkeypatch.setattr(angle_sense, "incidence_angle", mirrored)
    assert _run(tmp_path)["decision"] == ("down" if sense == "up" else "up")


def test_the_command_line_prints_and_writes_the_result(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("angle_sense_cli", SCRIPT)
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    with pytest.raises(SystemExit) as exc:
        cli.main(["--help"])
    assert exc.value.code == 0 and "plane-of-incidence" in capsys.readouterr().out
    root = tmp_path / "capture"
    _write_capture(root, "down")
    out = tmp_path / "out" / "sense.json"
    argv = [str(root), "--downscale", "1", "--bootstrap", "100", "--block", "1"]
    assert cli.main([*argv, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "below" in text and "top_quarter" in text and text.count("down") >= 3
    doc = json.loads(out.read_text())
    assert doc["results"][0]["config"] == PRIMARY and doc["results"][0]["decision"] == "down"
    assert len(doc["results"]) == 1 + sum(len(v) - 1 for v in ALTERNATIVES.values())
    assert cli.main([str(tmp_path / "nothing")]) == 2


def _mod_pi(angle: np.ndarray) -> np.ndarray:
    return (angle + math.pi / 2) % math.pi - math.pi / 2


def test_psi_is_the_plane_of_incidence_angle():
    """incidence_angle against the numpy geometry above: in each pixel's Mitsuba frame the
    specular AoLP is ψ and the diffuse one ψ + 90° (mod 180°); on the sensor plane the
    specular one is ψ; only rays pointing down are valid."""
    yaw, pitch, roll, fov, _ = CAMERAS[1]
    cam = _camera(yaw, pitch, roll, fov)
    intr = Intrinsics(cam["fx"], cam["fx"], WIDTH / 2, HEIGHT / 2)
    psi, valid = incidence_angle(cam["c2w"], intr, WIDTH, HEIGHT, N_UP)
    assert np.abs(_mod_pi(psi - _aolp(cam, "specular"))).max() < 1e-9
    assert np.abs(_mod_pi(psi + math.pi / 2 - _aolp(cam, "diffuse"))).max() < 1e-9
    image, _ = incidence_angle(cam["c2w"], intr, WIDTH, HEIGHT, N_UP, frame="image")
    assert np.abs(_mod_pi(image - _aolp(cam, "specular", "image"))).max() < 1e-9
    assert 1e-3 < np.abs(_mod_pi(image - psi)).max() < 0.3  # second order off-axis, not zero
    assert ((cam["d"] @ N_UP < 0) == valid).all() and 0 < valid.mean() < 1  # the horizon's in
    _, valid_up = incidence_angle(cam["c2w"], intr, WIDTH, HEIGHT, -N_UP)
    assert (valid_up == ~valid).all()  # a ceiling (normal −n): the rays above the horizon


def _stokes(alpha: np.ndarray) -> np.ndarray:
    return np.stack([np.ones_like(alpha), DOLP * np.cos(2 * alpha), DOLP * np.sin(2 * alpha)], -1)


def test_the_statistic_is_blind_to_specular_versus_diffuse_and_flips_with_the_mirror():
    yaw, pitch, roll, fov, _ = CAMERAS[0]
    cam = _camera(yaw, pitch, roll, fov)
    intr = Intrinsics(cam["fx"], cam["fx"], WIDTH / 2, HEIGHT / 2)
    region = np.ones((HEIGHT, WIDTH), bool)

    def stat(alpha):
        return statistic(view_sums(_stokes(alpha), cam["c2w"], intr, N_UP, region))

    spec, diff = stat(_aolp(cam, "specular")), stat(_aolp(cam, "diffuse"))
    mirrored = stat(-_aolp(cam, "specular"))
    assert spec["up"]["r"] == pytest.approx(1.0, abs=1e-9)
    assert diff["up"]["r"] == pytest.approx(1.0, abs=1e-9)
    assert spec["up"]["alignment"] == pytest.approx(1.0, abs=1e-9)
    assert mirrored["up"]["r"] == pytest.approx(-1.0, abs=1e-9)
    assert mirrored["down"]["r"] == pytest.approx(1.0, abs=1e-9)
    assert mirrored["down"]["agree"] == pytest.approx(1.0)
    # a constant AoLP offset (a turned polarizer, a rolled camera) leaves r as it is
    turned = stat(_aolp(cam, "specular") + math.radians(3.0))
    assert turned["up"]["r"] > 0.99 and turned["up"]["alignment"] < spec["up"]["alignment"]
    # pixels under the DoLP threshold do not count
    dim = view_sums(_stokes(_aolp(cam, "specular")), cam["c2w"], intr, N_UP, region, dolp_min=0.5)
    assert dim["n"] == 0 and math.isnan(statistic(dim)["up"]["r"])


def test_region_rules():
    obj = np.zeros((8, 6), bool)
    obj[2:5, 2:4] = True
    below = region_mask(obj, "below", 8, 6)
    assert below[5:].all() and not below[:5].any()
    assert region_mask(obj, "bottom_quarter", 8, 6).sum() == 2 * 6
    half = region_mask(obj, "bottom_half", 8, 6)
    assert half[4:].sum() == 4 * 6 - 2 and not half[:4].any()  # the object's row 4 is out
    assert region_mask(obj, "outside", 8, 6).sum() == 48 - 6
    assert region_mask(obj, "top_quarter", 8, 6).sum() == 2 * 6
    assert not region_mask(np.zeros((8, 6), bool), "below", 8, 6).any()
    assert not region_mask(None, "below", 8, 6).any()
    with pytest.raises(ValueError, match="region"):
        region_mask(obj, "table", 8, 6)


def test_world_up_from_camera_centres_on_half_a_ring():
    """Cameras on half a horizontal ring looking down at its centre: their mean up vector
    leans towards the ring's far side, the plane through their centres does not."""
    c2ws = np.stack([_camera(yaw, 30.0, 0.0, 50.0)["c2w"] for yaw in range(0, 181, 20)])
    assert world_up(c2ws, "centres") == pytest.approx(N_UP, abs=1e-12)
    mean = world_up(c2ws, "mean")
    assert math.degrees(math.acos(mean @ N_UP)) > 5.0
    # in turned worlds too, pointing up (the fitted plane's normal has no sign of its own)
    rng = np.random.default_rng(1)
    for _ in range(8):
        rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rot *= np.sign(np.linalg.det(rot))
        turned = c2ws.copy()
        turned[:, :3, :] = rot @ c2ws[:, :3, :]
        assert world_up(turned, "centres") == pytest.approx(rot @ N_UP, abs=1e-12)
    with pytest.raises(ValueError, match="up"):
        world_up(c2ws, "gravity")
