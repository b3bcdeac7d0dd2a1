"""The seed table: mean ± sample std against a hand computation, and each target judged per
run (a run that misses one is counted as missing it). The targets are README's current ones
(S2L2 ≥ 30 dB; Duff J ≥ 2, Jex ≥ 0.12; |Jex S2L2| ≤ 0.05; the seam-limit excess, Duff
Lex ≥ 0.12 and |Lex S2L2| ≤ 0.05); the retired throughput target and
the old S2L2 ≥ Duff − 0.2 dB are not among them."""

from __future__ import annotations

import pytest

from nesp_s2l2.experiments.seam_seeds import seed_table


def _run(psnr_s2l2, psnr_duff, j_duff, jex_duff, jex_s2l2, ratio, lex_duff=0.9, lex_s2l2=0.0):
    return {
        "s2l2": {
            "s0_psnr": psnr_s2l2,
            "jump_excess": jex_s2l2,
            "seam_limit_excess": lex_s2l2,
            "throughput_ratio": ratio,
        },
        "duff": {
            "s0_psnr": psnr_duff,
            "jump_score": j_duff,
            "jump_excess": jex_duff,
            "seam_limit_excess": lex_duff,
            "throughput_ratio": ratio,
        },
    }


def test_seed_table_mean_std_and_targets():
    runs = {
        "seed0": _run(30.5, 29.0, 2.5, 0.20, 0.01, 0.90),
        "seed1": _run(29.5, 28.9, 1.9, 0.10, -0.06, 0.80),  # misses every target
        "seed2": _run(31.5, 29.1, 3.0, 0.30, 0.00, 0.86, lex_duff=0.1, lex_s2l2=0.06),
    }
    table = seed_table(runs)
    # s2l2 s0 PSNR: mean 30.5, sample std 1.0
    assert "| s0 PSNR (dB) | 30.50 ± 1.00 | 29.00 ± 0.10 |" in table
    rows = {line.split("|")[1].strip(): line for line in table.splitlines() if "|" in line}
    assert rows["S2L2 s0 PSNR ≥ 30 dB"].rstrip().endswith("| 2/3 |")
    assert "29.5 ✗" in rows["S2L2 s0 PSNR ≥ 30 dB"]
    assert rows["Duff J ≥ 2"].rstrip().endswith("| 2/3 |")
    assert rows["Duff Jex ≥ 0.12"].rstrip().endswith("| 2/3 |")
    assert rows["−0.05 ≤ S2L2 Jex ≤ 0.05"].rstrip().endswith("| 2/3 |")
    assert rows["Duff Lex ≥ 0.12"].rstrip().endswith("| 2/3 |")
    assert "0.1 ✗" in rows["Duff Lex ≥ 0.12"]
    assert rows["−0.05 ≤ S2L2 Lex ≤ 0.05"].rstrip().endswith("| 2/3 |")
    targets = [label for label in rows if "≥" in label or "≤" in label]
    assert len(targets) == 6, targets  # no throughput target, no S2L2 − Duff gap
    assert "| ÷ bare-MLP samples/s | 0.85 ± 0.05 | 0.85 ± 0.05 |" in table  # still reported
    with pytest.raises(ValueError):
        seed_table({})
