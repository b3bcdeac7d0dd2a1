"""The Markdown of the spectral evidence: pooled tables, cost, per-band rows, held-out bands."""

from __future__ import annotations

from nesp_s2l2.data.spectral import band_name
from nesp_s2l2.eval.report import metrics_table
from nesp_s2l2.experiments.spectral.plan import nm_list

__all__ = ["TABLE_METRICS", "BAND_METRICS", "HELDOUT_METRICS", "band_rows", "summary_markdown"]

TABLE_METRICS = (
    "s0_psnr",
    "stokes_psnr",
    "s1_rmse",
    "s2_rmse",
    "s3_rmse",
    "band_rmse",
    "jump_score",
    "jump_excess",
    "gt_jump_score",
    "train_seconds",
    "steps",
    "samples_per_second",
)
HELDOUT_METRICS = (
    "s0_psnr",
    "stokes_psnr",
    "s1_rmse",
    "s2_rmse",
    "s3_rmse",
    "jump_score",
    "jump_excess",
)

BAND_METRICS = (
    ("s0_psnr", "s0 PSNR (dB)", "{:.2f}"),
    ("stokes_psnr", "Stokes PSNR (dB)", "{:.2f}"),
    ("jump_score", "J", "{:.2f}"),
    ("jump_excess", "Jex", "{:.3f}"),
)


def band_rows(results: dict[str, dict], bands: list[str]) -> str:
    """Markdown: one row per band; per run, s0 PSNR, Stokes PSNR, J and Jex of that band."""
    names = list(results)
    cols = [f"{n}: {label}" for n in names for _, label, _ in BAND_METRICS]
    lines = ["| band (nm) | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for b in bands:
        cells = []
        for n in names:
            m = results[n].get("per_channel", {}).get(b)
            for key, _, fmt in BAND_METRICS:
                value = None if m is None else m[key]
                cells.append("–" if value is None else fmt.format(value))
        if any(c != "–" for c in cells):
            lines.append(f"| {b} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def summary_markdown(
    root: str,
    bands: list[float],
    split: str,
    views: int,
    main: dict[str, dict],
    cost: dict[str, dict],
    heldout: dict[str, dict],
) -> str:
    """``summary.md``: the all-band runs pooled and per band, their cost, the held-out bands.
    ``main``, ``heldout``: metrics by label; ``views``: test views scored."""
    even, odd = bands[::2], bands[1::2]
    names = [band_name(b) for b in bands]
    md = [
        f"# Spectral evidence ({root}: {len(bands)} bands {names[0]}–{names[-1]} nm, "
        f"split {split!r}, {views} views)",
        "",
        "## All bands: λ-conditioned and band-as-channel, S2L2 and Duff (pooled over bands)",
        "",
        metrics_table(main, TABLE_METRICS, markdown=True),
        "",
        "## Cost",
        "",
        "| run | head outputs | parameters | FLOPs / sample | steps | samples / s |",
        "|---|---:|---:|---:|---:|---:|",
        *[
            f"| {k} | {v['head_outputs']} | {v['parameters']} | {v['flops_per_sample']} | "
            f"{v['steps']} | {v['samples_per_second']:.3g} |"
            for k, v in cost.items()
        ],
        "",
        "## Per band (λ-conditioned and band-as-channel)",
        "",
        band_rows(main, names),
        "",
        "## Held-out wavelengths: trained on " + nm_list(even) + ", scored at " + nm_list(odd),
        "",
        metrics_table(heldout, HELDOUT_METRICS, markdown=True),
        "",
        band_rows(heldout, names),
        "",
    ]
    return "\n".join(md)
