"""The seam demo over several training seeds: mean ± std of each head's metrics and the seam
targets (README's results table, docs/quality.md's status) checked run by run
(``scripts/seam_seeds.py`` is the command line).

Input: the ``summary.json`` of each ``nesp-s2l2 rf-demo --out <run> train.seed=<k>`` call
(``{head: metrics}``). The targets are those of the default demo
(``configs/experiments/demo.yaml``): S2L2 s0 PSNR ≥ 30 dB; Duff J ≥ 2 and Jex ≥ 0.12;
|Jex(S2L2)| ≤ 0.05; and, in the seam-limit metric that a smeared or sharpened flip cannot
escape (:mod:`nesp_s2l2.eval.seam_limit`), Duff Lex ≥ 0.12 and |Lex(S2L2)| ≤ 0.05. The
pipeline ÷ bare-MLP samples/s ratio is reported in the metrics table but is no target any
more (the 0.85 target was retired: docs/history.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from nesp_s2l2.eval.report import METRICS, metric_value

__all__ = ["SEED_METRICS", "SEAM_TARGETS", "TARGETS", "seam_holds", "seed_table"]

SEED_METRICS = (
    "s0_psnr",
    "stokes_psnr",
    "band_rmse",
    "jump_score",
    "jump_excess",
    "seam_limit_rmse",
    "seam_limit_floor",
    "seam_limit_excess",
    "seam_limit_jump",
    "steps",
    "samples_per_ray",
    "throughput_ratio",
)

Check = Callable[[dict[str, dict]], float | None]


def _get(head: str, key: str) -> Check:
    return lambda run: metric_value(run.get(head, {}), key)


# (label, value of one run, passes?). The seam itself: Duff's jump shows, S2L2's does not
SEAM_TARGETS: tuple[tuple[str, Check, Callable[[float], bool]], ...] = (
    ("Duff J ≥ 2", _get("duff", "jump_score"), lambda v: v >= 2.0),
    ("Duff Jex ≥ 0.12", _get("duff", "jump_excess"), lambda v: v >= 0.12),
    ("−0.05 ≤ S2L2 Jex ≤ 0.05", _get("s2l2", "jump_excess"), lambda v: abs(v) <= 0.05),
)
TARGETS: tuple[tuple[str, Check, Callable[[float], bool]], ...] = (
    ("S2L2 s0 PSNR ≥ 30 dB", _get("s2l2", "s0_psnr"), lambda v: v >= 30.0),
    *SEAM_TARGETS,
    ("Duff Lex ≥ 0.12", _get("duff", "seam_limit_excess"), lambda v: v >= 0.12),
    ("−0.05 ≤ S2L2 Lex ≤ 0.05", _get("s2l2", "seam_limit_excess"), lambda v: abs(v) <= 0.05),
)


def seam_holds(run: dict[str, dict]) -> bool:
    """Whether one seed's run (``{"s2l2": metrics, "duff": metrics}``) meets every
    :data:`SEAM_TARGETS` criterion (a missing metric does not)."""
    values = [(value(run), ok) for _, value, ok in SEAM_TARGETS]
    return all(v is not None and ok(v) for v, ok in values)


def _mean_std(values: list[float]) -> tuple[float, float]:
    mean = sum(values) / len(values)
    var = sum((v - mean) ** 2 for v in values) / (len(values) - 1) if len(values) > 1 else 0.0
    return mean, math.sqrt(var)


def seed_table(runs: dict[str, dict[str, dict]]) -> str:
    """Markdown: per head, mean ± std (sample std, n − 1) of :data:`SEED_METRICS` over
    ``runs`` (``{run name: {head: metrics}}``), then every target per run and how many pass."""
    if not runs:
        raise ValueError("seed_table: no runs")
    names = list(runs)
    heads = [h for h in ("s2l2", "duff") if any(h in r for r in runs.values())]
    heads += sorted({h for r in runs.values() for h in r} - set(heads))
    lines = [f"Over {len(names)} runs: {', '.join(names)} (mean ± std).", ""]
    lines += ["| metric | " + " | ".join(heads) + " |", "|---|" + "---:|" * len(heads)]
    for key in SEED_METRICS:
        cells = []
        for head in heads:
            vals = [metric_value(r.get(head, {}), key) for r in runs.values()]
            vals = [float(v) for v in vals if v is not None]
            if not vals:
                cells.append("–")
                continue
            mean, std = _mean_std(vals)
            fmt = METRICS[key].fmt.replace(":d", ":.0f")
            cells.append(f"{fmt.format(mean)} ± {fmt.format(std)}")
        lines.append(f"| {METRICS[key].label} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| target | " + " | ".join(names) + " | met |",
        "|---|" + "---:|" * (len(names) + 1),
    ]
    for label, value, ok in TARGETS:
        cells, met = [], 0
        for run in runs.values():
            v = value(run)
            if v is None:
                cells.append("–")
                continue
            passed = ok(v)
            met += passed
            cells.append(f"{v:.3g} {'✓' if passed else '✗'}")
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {met}/{len(names)} |")
    return "\n".join(lines) + "\n"
