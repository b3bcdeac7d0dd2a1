"""The spectral evidence pipeline: interpolation in λ, the run plan, and the whole script on
the 3-band tiny preset (8 short runs, two at a time)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from nesp_s2l2.experiments.spectral import evidence_runs, interpolate_bands

REPO = Path(__file__).resolve().parents[2]


def test_interpolation_in_wavelength_is_exact_for_linear_spectra():
    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(3, 2, 1, 4, generator=g), torch.randn(3, 2, 1, 4, generator=g)
    bands = [450.0, 470.0, 500.0, 560.0]

    def spectrum(nm: list[float]) -> torch.Tensor:  # (3, 2, K, 4), linear in the wavelength
        return torch.cat([a + b * (w - 500.0) / 100.0 for w in nm], dim=2)

    got = interpolate_bands(spectrum(bands), bands, [455.0, 470.0, 530.0, 559.0])
    torch.testing.assert_close(got, spectrum([455.0, 470.0, 530.0, 559.0]))
    # beyond the ends: the end bands (no extrapolation)
    torch.testing.assert_close(
        interpolate_bands(spectrum(bands), bands, [400.0])[:, :, 0], spectrum([450.0])[:, :, 0]
    )


def test_evidence_runs_hold_out_every_other_band():
    runs = {r.name: r for r in evidence_runs([450.0, 460.0, 470.0, 480.0, 490.0], ("s2l2",))}
    assert set(runs) == {"lambda_s2l2", "channels_s2l2", "heldout_s2l2", "channels_even_s2l2"}
    held = runs["heldout_s2l2"].overrides
    assert "data.bands_nm=[450, 470, 490]" in held and "eval.bands_nm=[460, 480]" in held
    assert "model.spectral=false" in runs["channels_even_s2l2"].overrides


@pytest.mark.slow
@pytest.mark.mitsuba
def test_evidence_script_on_the_tiny_preset(tmp_path, monkeypatch, load_script, spectral_tiny):
    monkeypatch.chdir(REPO)
    spectral_evidence = load_script("spectral_evidence")

    out = tmp_path / "ev"
    rc = spectral_evidence.main(
        [
            "--config",
            "configs/experiments/spectral_tiny.yaml",
            "--out",
            str(out),
            "--no-progress",
            f"data.root={spectral_tiny}",
            "train.steps=12",
            "train.eval_every=6",
        ]
    )
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["even_nm"] == [500.0, 600.0] and summary["odd_nm"] == [550.0]
    held = summary["heldout"]["S2L2 λ, held-out bands"]
    assert list(held["per_channel"]) == ["550"]
    assert summary["heldout"]["ground truth interpolated in λ"]["s0_psnr"] > 20
    assert summary["cost"]["S2L2 λ-conditioned"]["head_outputs"] == 12
    assert summary["cost"]["S2L2 band-as-channel"]["head_outputs"] == 36
    for name in ("spectral_bands", "spectral_time", "spectral_pixels", "spectral_seam"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000
    assert "Held-out wavelengths" in (out / "summary.md").read_text()
