"""float32 against float64 training of the same field (experiments/precision.py)."""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.experiments.precision import precision_agreement


@pytest.mark.slow
def test_float32_and_float64_training_agree():
    # Measured (20 steps, s2l2): |ΔPSNR| 2e-5 dB, Stokes RMSE 2e-6 relative, parameters
    # 0.02 % apart (rounding differences grow with the steps: 0.5 % after 60 steps).
    torch.set_num_threads(1)
    r = precision_agreement("s2l2", steps=20, size=8, batch=128)
    assert r["nonfinite"] == 0
    assert r["psnr_diff_db"] < 0.01
    assert r["stokes_rmse_rel_diff"] < 1e-3
    assert r["param_rel_diff"] < 0.01
