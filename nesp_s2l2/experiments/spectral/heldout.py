"""Held-out wavelengths: interpolation in λ, and the scores at the bands a run never saw
(λ-conditioned runs, band-as-channel runs and the ground truth interpolated in λ)."""

from __future__ import annotations

import torch

from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.spectral import band_name, select_bands
from nesp_s2l2.data.types import PolarDataset, View
from nesp_s2l2.eval.views import ViewScorer, evaluate_views, render_view
from nesp_s2l2.experiments.spectral.plan import HEAD_LABEL
from nesp_s2l2.fields.heads import singular_set
from nesp_s2l2.model import PolarRadianceModel

__all__ = ["interpolate_bands", "view_directions", "score_interpolated", "heldout_scores"]


def interpolate_bands(
    stokes: torch.Tensor, from_nm: list[float], to_nm: list[float]
) -> torch.Tensor:
    """Linear interpolation in the wavelength of ``(H, W, K, 4)`` camera-frame Stokes at
    ``from_nm`` (increasing) to ``(H, W, len(to_nm), 4)`` at ``to_nm`` (clamped at the ends).
    Valid per pixel: both bands' Stokes are in the same frame of the same ray, and a convex
    combination of physical Stokes vectors is physical."""
    src = torch.tensor(from_nm, dtype=torch.float64)
    out = []
    for w in to_nm:
        j = int(
            torch.searchsorted(src, torch.tensor(w, dtype=torch.float64)).clamp(1, len(src) - 1)
        )
        t = float(((w - src[j - 1]) / (src[j] - src[j - 1])).clamp(0.0, 1.0))
        out.append((1 - t) * stokes[:, :, j - 1] + t * stokes[:, :, j])
    return torch.stack(out, dim=2)


def view_directions(view: View) -> torch.Tensor:
    return view_rays(view).directions.reshape(view.height, view.width, 3)


def score_interpolated(
    views_odd: list[View],
    predictions: list[torch.Tensor],
    even: list[float],
    odd: list[float],
    singular: str,
    band_degrees: float,
) -> dict:
    """Metrics at the odd bands of even-band images interpolated in λ (ground truth or a
    band-as-channel model's renders, ``predictions`` per view ``(H, W, K_even, 4)``)."""
    scorer = ViewScorer(singular, band_degrees, [band_name(w) for w in odd])
    for view, pred in zip(views_odd, predictions, strict=True):
        scorer.add(view, interpolate_bands(pred, even, odd).float(), view_directions(view))
    return scorer.result()


def heldout_scores(
    dataset: PolarDataset,
    models: dict[str, PolarRadianceModel],
    results: dict[str, dict],
    heads: tuple[str, ...],
    split: str,
    chunk: int,
    band_degrees: float,
) -> dict[str, dict]:
    """Metrics by label: per head, the held-out λ run at the odd bands (its ``metrics.json``)
    and at its own even bands, the even-band band-as-channel run interpolated in λ to the odd
    bands; and the ground truth interpolated in λ from the even bands to the odd ones (how
    far a perfect channel model interpolated in λ gets). ``models``, ``results``: by run name
    (:func:`~nesp_s2l2.experiments.spectral.plan.evidence_runs`), models on the CPU."""
    bands = dataset.wavelengths_nm
    even, odd = bands[::2], bands[1::2]
    odd_views = select_bands(dataset, odd, "odd bands").splits[split]
    even_views = select_bands(dataset, even, "even bands").splits[split]
    heldout: dict[str, dict] = {}
    for head in heads:
        model = models[f"heldout_{head}"]
        heldout[f"{HEAD_LABEL[head]} λ, held-out bands"] = results[f"heldout_{head}"]
        heldout[f"{HEAD_LABEL[head]} λ, its training bands"] = evaluate_views(
            model,
            even_views,
            chunk,
            band_degrees,
            "cpu",
            wavelengths_nm=even,
            channel_names=[band_name(w) for w in even],
        )
        ch = models[f"channels_even_{head}"]
        preds = [render_view(ch, v, chunk)["stokes"] for v in even_views]
        heldout[f"{HEAD_LABEL[head]} channels + λ interpolation"] = score_interpolated(
            odd_views, preds, even, odd, singular_set(head), band_degrees
        )
    gt_even = [torch.as_tensor(v.stokes, dtype=torch.float32) for v in even_views]
    heldout["ground truth interpolated in λ"] = score_interpolated(
        odd_views, gt_even, even, odd, "duff_plane", band_degrees
    )
    return heldout
