"""The metrics of a trained run, named once: key in ``metrics.json``, label, number format; and
the tables built from them (the seam demo's side-by-side table, ``nesp-train``'s summary line,
the world-pose table). Dotted keys reach into nested entries (``bands.duff_plane.jump_score``).
A Stokes component the evaluation data did not observe (s3 of a polarization camera:
``s3_observed: false``, ``s3_rmse: null``) shows as "not observed", other missing values as
"–".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = [
    "Metric",
    "METRICS",
    "FIELD_METRICS",
    "OBJECT_METRICS",
    "DEMO_METRICS",
    "SUMMARY_METRICS",
    "NOT_OBSERVED",
    "metric_value",
    "metrics_table",
    "summary_line",
]


@dataclass(frozen=True)
class Metric:
    key: str  # key in metrics.json (dotted: nested)
    label: str
    fmt: str  # format of one value
    observed: str | None = None  # key of the flag saying whether the data held this quantity


NOT_OBSERVED = "not observed"

METRICS: dict[str, Metric] = {
    m.key: m
    for m in (
        Metric("s0_psnr", "s0 PSNR (dB)", "{:.2f}", "s0_observed"),
        Metric("stokes_psnr", "Stokes PSNR (dB)", "{:.2f}"),
        Metric("s1_rmse", "s1 RMSE", "{:.4f}", "s1_observed"),
        Metric("s2_rmse", "s2 RMSE", "{:.4f}", "s2_observed"),
        Metric("s3_rmse", "s3 RMSE", "{:.4f}", "s3_observed"),
        Metric("s1_psnr", "s1 PSNR (dB)", "{:.2f}", "s1_observed"),
        Metric("s2_psnr", "s2 PSNR (dB)", "{:.2f}", "s2_observed"),
        Metric("band_rmse", "band RMSE (s1,s2)", "{:.4f}"),
        Metric("outside_rmse", "outside RMSE (s1,s2)", "{:.4f}"),
        Metric("jump_score", "jump score J", "{:.2f}"),
        Metric("jump_excess", "excess jump Jex", "{:.3f}"),
        Metric("gt_jump_score", "J of ground truth", "{:.2f}"),
        Metric("bands.duff_plane.jump_score", "J at the Duff plane", "{:.2f}"),
        Metric("bands.duff_plane.jump_excess", "Jex at the Duff plane", "{:.3f}"),
        Metric("seam_limit_rmse", "seam-limit RMSE (s1,s2)", "{:.4f}"),
        Metric("seam_limit_floor", "its floor for a Duff head", "{:.4f}"),
        Metric("seam_limit_excess", "seam-limit excess Lex", "{:.3f}"),
        Metric("seam_limit_jump", "jump at the plane itself", "{:.3f}"),
        Metric("s0_psnr_object", "s0 PSNR in the object (dB)", "{:.2f}"),
        Metric("s1_rmse_object", "s1 RMSE in the object", "{:.4f}"),
        Metric("s2_rmse_object", "s2 RMSE in the object", "{:.4f}"),
        Metric("aolp_error_object_deg", "AoLP error in the object (deg)", "{:.2f}"),
        Metric("aolp_pixels_object", "its pixels (DoLP > 0.1)", "{:d}"),
        Metric("aolp_error_reference_deg", "AoLP error vs the capture's maps (deg)", "{:.2f}"),
        Metric("aolp_pixels_reference", "its pixels", "{:d}"),
        Metric("train_seconds", "train seconds", "{:.0f}"),
        Metric("steps", "steps", "{:d}"),
        Metric("samples_per_ray", "samples / ray", "{:.1f}"),
        Metric("samples_per_second", "samples / s", "{:.3g}"),
        Metric("throughput_ratio", "÷ bare-MLP samples/s", "{:.2f}"),
    )
}

# Held-out quality of a field (world-pose and sweep tables).
FIELD_METRICS = (
    "s0_psnr",
    "s1_rmse",
    "s2_rmse",
    "band_rmse",
    "outside_rmse",
    "jump_score",
    "jump_excess",
    "seam_limit_excess",
)
# Inside a real capture's object masks (present only for views with View.object_mask).
OBJECT_METRICS = (
    "s0_psnr_object",
    "s1_rmse_object",
    "s2_rmse_object",
    "aolp_error_object_deg",
    "aolp_pixels_object",
    "aolp_error_reference_deg",
    "aolp_pixels_reference",
)
# The seam demo's side-by-side table: every metric but the object ones (its synthetic views
# have no object masks).
DEMO_METRICS = tuple(k for k in METRICS if k not in OBJECT_METRICS)
# nesp-train's closing line.
SUMMARY_METRICS = (
    "s0_psnr",
    "stokes_psnr",
    "s1_rmse",
    "s2_rmse",
    "s3_rmse",
    "band_rmse",
    "outside_rmse",
    "jump_score",
    "jump_excess",
    "seam_limit_excess",
    "train_seconds",
    "samples_per_second",
    "throughput_ratio",
)


def metric_value(metrics: dict, key: str) -> Any:
    """``metrics[key]``, following dots into nested dicts; None when absent."""
    value: Any = metrics
    for part in key.split("."):
        value = value.get(part) if isinstance(value, dict) else None
    return value


def _not_observed(metrics: dict, key: str) -> bool:
    """True when ``metrics`` say the data held no entry of metric ``key``'s quantity."""
    flag = METRICS[key].observed if key in METRICS else None
    return flag is not None and metric_value(metrics, flag) is False


def _cell(metrics: dict, key: str) -> str:
    value = metric_value(metrics, key)
    if value is None:
        return NOT_OBSERVED if _not_observed(metrics, key) else "–"
    return METRICS[key].fmt.format(value)


def metrics_table(
    results: dict[str, dict], keys: tuple[str, ...] = DEMO_METRICS, markdown: bool = False
) -> str:
    """Side-by-side table of ``{run name: metrics}``, one row per metric (plain text, or
    Markdown); a quantity the data did not observe shows as "not observed", another missing
    value as "–"."""
    names = list(results)
    rows = [(METRICS[k].label, [_cell(results[n], k) for n in names]) for k in keys]
    if markdown:
        lines = ["| metric | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
        lines += [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows]
        return "\n".join(lines)
    w = max(len(label) for label, _ in rows)
    cw = max(10, *(len(n) for n in names))
    lines = [" " * w + "  " + "  ".join(n.rjust(cw) for n in names)]
    lines += [
        label.ljust(w) + "  " + "  ".join(c.rjust(cw) for c in cells) for label, cells in rows
    ]
    return "\n".join(lines)


def summary_line(metrics: dict, keys: tuple[str, ...] = SUMMARY_METRICS) -> str:
    """``head=s2l2, s0_psnr=26.18, …`` of the keys present (``s3_rmse=not observed`` for a
    quantity the data did not observe)."""
    parts = [f"head={metrics.get('head')}"] if "head" in metrics else []
    for k in keys:
        v = metric_value(metrics, k)
        if v is None and _not_observed(metrics, k):
            parts.append(f"{k}={NOT_OBSERVED}")
        elif v is not None:
            parts.append(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}")
    return ", ".join(parts)
