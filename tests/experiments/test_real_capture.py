"""The noise ceiling of a polarizer-angle capture (:mod:`nesp_s2l2.experiments.real_capture`)
on captures written here: exact Malus images, the same with known independent noise, and a
breach of Malus's law in one image."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nesp_s2l2.experiments.real_capture import ANGLES, malus_noise_ceiling


def _write(root, view, images):
    for angle, image in zip(ANGLES, images, strict=True):
        folder = root / f"I-{angle:02d}"
        folder.mkdir(parents=True, exist_ok=True)
        np.save(folder / f"{view}.npy", image.astype(np.float32))


def _malus(shape, seed):
    rng = np.random.default_rng(seed)
    s0 = rng.uniform(0.2, 1.0, shape)
    dolp, aolp = rng.uniform(0, 0.5, shape), rng.uniform(0, math.pi, shape)
    s1, s2 = s0 * dolp * np.cos(2 * aolp), s0 * dolp * np.sin(2 * aolp)
    return [
        0.5 * (s0 + s1 * math.cos(2 * math.radians(a)) + s2 * math.sin(2 * math.radians(a)))
        for a in ANGLES
    ]


def test_exact_malus_images_have_no_residual(tmp_path):
    _write(tmp_path, "000", _malus((16, 16, 3), 0))
    out = malus_noise_ceiling(tmp_path, ["000"], "linear")
    assert out["residual_rms"] < 1e-7 and out["s0_psnr_ceiling"] > 120


def test_independent_noise_is_recovered_as_the_s0_noise(tmp_path):
    sigma = 0.01
    rng = np.random.default_rng(1)
    for view in ("000", "001"):
        images = [im + rng.normal(0, sigma, im.shape) for im in _malus((120, 120, 3), 2)]
        _write(tmp_path, view, images)
    out = malus_noise_ceiling(tmp_path, ["000", "001"], "linear")
    # s0 = ΣI / 2 has noise σ: its RMSE against the truth is what the ceiling claims
    assert out["s0_noise_rmse"] == pytest.approx(sigma, rel=0.02)
    assert out["s0_psnr_ceiling"] == pytest.approx(-20 * math.log10(sigma), abs=0.2)


def test_a_breach_of_malus_law_in_one_image_is_a_quarter_residual(tmp_path):
    images = _malus((8, 8, 1), 3)
    images[1] = images[1] + 0.04  # the 45° image 0.04 too bright
    _write(tmp_path, "000", images)
    out = malus_noise_ceiling(tmp_path, ["000"], "linear")
    assert out["residual_rms"] == pytest.approx(0.01, rel=1e-5)


def test_a_missing_image_is_named(tmp_path):
    _write(tmp_path, "000", _malus((4, 4, 1), 4))
    (tmp_path / "I-90" / "000.npy").unlink()
    with pytest.raises(FileNotFoundError, match="I-90"):
        malus_noise_ceiling(tmp_path, ["000"], "linear")
