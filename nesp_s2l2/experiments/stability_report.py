"""The numerical-stability report of every head where frame fields fail
(:mod:`nesp_s2l2.eval.stability`; the float32/float64 training check:
:mod:`nesp_s2l2.experiments.precision`), as ``scripts/stability.py`` writes it:

1. Gradients of an MSE step at directions exactly on ±ẑ and on the world xy-plane,
   polarized and at zero polarization, float32 and float64: NaN/inf counts of the gradients
   w.r.t. the raw outputs and the directions, and the largest finite magnitude.
2. Largest direction gradient ε = 1e-2, 1e-4, 1e-6 rad from each singular set.
3. Continuity: |Δ(s1, s2)|/s0 of the same raw outputs on the two sides of each set, ε away.
4. float32 vs float64: the same field trained from the same weights on the same batches.
"""

from __future__ import annotations

import torch

from nesp_s2l2.eval.stability import (
    SINGULAR_CASES,
    STABILITY_HEADS,
    continuity_check,
    gradient_check,
    near_singular_directions,
    singular_directions,
)
from nesp_s2l2.experiments.precision import precision_agreement
from nesp_s2l2.fields.heads import HEAD_NAMES

__all__ = ["EPSILONS", "stability_report", "nonfinite_s2l2_cases"]

EPSILONS = (1e-2, 1e-4, 1e-6)


def _epsilon_table(title: str) -> list[str]:
    """A section header and a table head with one column per ε."""
    return [
        "",
        f"## {title}",
        "",
        "| head | set | " + " | ".join(f"ε = {e:g}" for e in EPSILONS) + " |",
        "|---|---|" + "---|" * len(EPSILONS),
    ]


def stability_report(steps: int = 60) -> tuple[dict, str]:
    """(the report as data, its markdown tables); ``steps`` training steps of the
    float32/float64 check."""
    report: dict = {"gradients": [], "near": [], "continuity": [], "precision": []}
    lines = [
        "## Gradients exactly at the singular directions",
        "",
        "NaN/inf entries of ∂loss/∂raw and ∂loss/∂z (of the entries), largest finite "
        "|∂loss/∂z|; polarized targets / zero polarization.",
        "",
        "| head | set | dtype | polarized: NaN raw, NaN z, max ∂z | "
        "zero pol.: NaN raw, NaN z, max ∂z |",
        "|---|---|---|---|---|",
    ]
    for head in STABILITY_HEADS:
        for case in SINGULAR_CASES:
            for dt in (torch.float32, torch.float64):
                cells = []
                for pol in (True, False):
                    r = gradient_check(head, singular_directions(case, dt), pol)
                    report["gradients"].append(
                        {"head": head, "set": case, "dtype": str(dt), "polarized": pol, **r}
                    )
                    cells.append(
                        f"{r['nonfinite_raw']}/{r['entries_raw']}, "
                        f"{r['nonfinite_dir']}/{r['entries_dir']}, "
                        f"{r['max_grad_dir']:.2g}"
                    )
                lines.append(f"| {head} | {case} | {str(dt)[6:]} | {cells[0]} | {cells[1]} |")
    lines += _epsilon_table("Largest |∂loss/∂z| at ε radians from the set (float64)")
    for head in STABILITY_HEADS:
        for case in ("+z", "xy_plane"):
            vals = [
                gradient_check(head, near_singular_directions(case, e)[0])["max_grad_dir"]
                for e in EPSILONS
            ]
            report["near"].append({"head": head, "set": case, "eps": EPSILONS, "max": vals})
            lines.append(f"| {head} | {case} | " + " | ".join(f"{v:.3g}" for v in vals) + " |")
    lines += _epsilon_table("Continuity: max |Δ(s1, s2)|/s0 of the same raw outputs across the set")
    for head in HEAD_NAMES:
        for case in SINGULAR_CASES:
            vals = [continuity_check(head, case, e) for e in EPSILONS]
            report["continuity"].append({"head": head, "set": case, "eps": EPSILONS, "jump": vals})
            lines.append(f"| {head} | {case} | " + " | ".join(f"{v:.3g}" for v in vals) + " |")
    lines += [
        "",
        f"## float32 vs float64 training ({steps} steps, analytic scene)",
        "",
        "| head | s0 PSNR f32 | s0 PSNR f64 | abs ΔPSNR (dB) | Stokes RMSE rel. diff | "
        "‖Δθ‖/‖θ‖ | non-finite params |",
        "|---|---|---|---|---|---|---|",
    ]
    for head in HEAD_NAMES:
        r = precision_agreement(head, steps=steps)
        report["precision"].append(r)
        lines.append(
            f"| {head} | {r['s0_psnr_32']:.3f} | {r['s0_psnr_64']:.3f} | "
            f"{r['psnr_diff_db']:.2g} | {r['stokes_rmse_rel_diff']:.2g} | "
            f"{r['param_rel_diff']:.2g} | {r['nonfinite']} |"
        )
    return report, "\n".join(lines) + "\n"


def nonfinite_s2l2_cases(report: dict) -> list[dict]:
    """The gradient cases of the S2L2 head with a non-finite entry (there should be none)."""
    return [
        g
        for g in report["gradients"]
        if g["head"] == "s2l2"
        and (g["nonfinite_raw"] or g["nonfinite_dir"] or g["nonfinite_output"])
    ]
