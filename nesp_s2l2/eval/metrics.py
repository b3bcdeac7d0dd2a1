"""Held-out-view metrics, including the singular-band metrics of the seam demo.

All metrics pool every pixel (and colour channel) of every evaluated view. With the peak
value 1 (images are linear radiance of about unit scale):

- ``s0_psnr`` = −10 log10 MSE(s0); ``s1_rmse``, ``s2_rmse``, ``s3_rmse``; ``s1_psnr``,
  ``s2_psnr`` (the same with peak 1);
- ``stokes_psnr`` = −10 log10 of the MSE over all four Stokes components (NeSpoF's joint PSNR).

Masks (``(H, W, C, 4)`` bool per view, True = observed; :mod:`nesp_s2l2.data.types`): only
observed entries count. A component with no observed entry (s3 of a division-of-focal-plane
camera) is "not observed": its metrics are ``None`` (JSON null) and ``s<k>_observed`` is
False; ``stokes_psnr`` is then the MSE over the observed entries. The band RMSEs use the
(pixel, channel) entries where s1 and s2 are both observed, the jump metrics the pixel pairs
whose two pixels have s1 and s2 observed in every channel.

Singular-band metrics, for a singular set of directions (the head's frame field's, see
:func:`nesp_s2l2.fields.heads.singular_set`), on WORLD PROPAGATION directions z = −d:

- ``duff_plane``: the world xy-plane, where the Duff frame flips (z_z changes sign; z_z ≥ 0
  is the upper branch, as in the Duff formula). Band: |elevation of z| < band°.
- ``poles``: ±ẑ, where the θφ frame is singular. Band: angle to ±ẑ < band°.
- ``band_rmse`` / ``outside_rmse``: RMSE of (s1, s2) over the pixels in / outside the band.
- Jump steps: for 4-neighbour pixel pairs, the step is |Δ(s1, s2)| (Euclidean norm of the
  difference of (s1, s2), averaged over colour channels). A pair *straddles* the set when
  z_z changes sign between the two pixels (duff_plane) or when the azimuth of z jumps by more
  than 90° (poles). Its *away* pairs are the pairs one pixel further along the same image
  axis, on both sides (excluding straddling ones).
- ``jump_score`` J = mean step of straddling pairs ÷ mean step of away pairs (ground truth
  ≈ 1: the field is continuous there).
- ``jump_excess`` Jex = (mean straddling step − mean away step) ÷ the ground truth's (s1, s2)
  RMS in the band, sqrt(mean(s1² + s2²)).
  Sets that no pixel pair straddles give ``None`` (JSON null) for J and Jex.

Inside a real capture's object (:class:`ObjectAccumulator`; views with ``View.object_mask``,
e.g. ``masks/`` of the ``angles`` format; the keys are absent when no view has one), over the
object-mask pixels only, observed entries only:

- ``s0_psnr_object``, ``s1_rmse_object``, ``s2_rmse_object``: as ``s0_psnr``, ``s1_rmse``,
  ``s2_rmse`` (peak 1, colour channels pooled);
- ``aolp_error_object_deg``: the mean AoLP difference modulo 180° (min(|Δ|, 180° − |Δ|), in
  degrees) between the prediction and the MEASURED AoLP (the target Stokes'), over the
  object pixels whose s0, s1, s2 are observed in every colour channel and whose measured DoLP
  exceeds :data:`AOLP_MIN_DOLP` (0.1); AoLP and DoLP of a pixel are those of its Stokes summed
  over the colour channels. ``aolp_pixels_object``: how many pixels counted;
- ``aolp_error_reference_deg``: the same against the capture's own AoLP maps
  (``View.reference_aolp``, radians in our camera frame), on the same pixels, over the views
  that have a map (``aolp_pixels_reference`` pixels); absent when none has.
"""

from __future__ import annotations

import math

import torch

from nesp_s2l2.stokes import aolp, degree_of_linear_polarization

__all__ = [
    "psnr",
    "SINGULAR_SETS",
    "AOLP_MIN_DOLP",
    "aolp_distance",
    "MetricAccumulator",
    "ObjectAccumulator",
]

SINGULAR_SETS = ("duff_plane", "poles")
AOLP_MIN_DOLP = 0.1  # the measured DoLP above which a pixel's AoLP is scored


def psnr(mse: float, peak: float = 1.0) -> float:
    """10 log10(peak² / mse) (inf for mse = 0)."""
    return float("inf") if mse <= 0 else 10.0 * math.log10(peak * peak / mse)


def aolp_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """|a − b| modulo π, folded to [0, π/2]: min(|Δ|, π − |Δ|) of AoLPs in radians (an AoLP
    and the same + π are one polarization)."""
    diff = torch.remainder(a - b, math.pi)
    return torch.minimum(diff, math.pi - diff)


def _pair_masks(straddle: torch.Tensor, dim: int) -> torch.Tensor:
    """Away-pair mask: pairs adjacent (along ``dim``) to a straddling pair, not straddling."""
    away = torch.zeros_like(straddle)
    n = straddle.shape[dim]
    if n > 1:
        away.narrow(dim, 0, n - 1).logical_or_(straddle.narrow(dim, 1, n - 1))
        away.narrow(dim, 1, n - 1).logical_or_(straddle.narrow(dim, 0, n - 1))
    return away & ~straddle


def _check_view_stokes(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None) -> None:
    """One-line ValueError unless ``pred`` and ``target`` are equal ``(H, W, C, 4)`` shapes and
    ``mask`` is None or a bool tensor of that shape (the accumulators' common input)."""
    if pred.shape != target.shape or pred.dim() != 4 or pred.shape[-1] != 4:
        raise ValueError(
            f"pred, target: expected equal (H, W, C, 4) shapes, got {tuple(pred.shape)}, "
            f"{tuple(target.shape)}"
        )
    if mask is not None and (mask.shape != target.shape or mask.dtype != torch.bool):
        raise ValueError(
            f"mask: expected a bool tensor shaped like the target {tuple(target.shape)}, "
            f"got {mask.dtype} {tuple(mask.shape)}"
        )


class _SetStats:
    def __init__(self) -> None:
        self.band_sq = 0.0
        self.band_n = 0
        self.out_sq = 0.0
        self.out_n = 0
        self.gt_band_sq = 0.0
        self.seam_sum = 0.0
        self.seam_n = 0
        self.away_sum = 0.0
        self.away_n = 0
        self.gt_seam_sum = 0.0
        self.gt_away_sum = 0.0


class MetricAccumulator:
    """Collect per-view predictions and ground truth; :meth:`result` gives the metrics.

    Args:
        band_degrees: half-width of the singular bands.
    """

    def __init__(self, band_degrees: float = 2.0) -> None:
        self.band = math.radians(band_degrees)
        self.sq = torch.zeros(4, dtype=torch.float64)
        self.counts = torch.zeros(4, dtype=torch.int64)  # observed entries per component
        self.views = 0
        self.sets = {name: _SetStats() for name in SINGULAR_SETS}

    @torch.no_grad()
    def add(
        self,
        pred: torch.Tensor,
        target: torch.Tensor,
        ray_directions: torch.Tensor,
        mask: torch.Tensor | None = None,
    ) -> None:
        """One view: ``pred``, ``target`` ``(H, W, C, 4)`` camera-frame Stokes;
        ``ray_directions`` ``(H, W, 3)`` camera ray directions d (into the scene); ``mask``
        ``(H, W, C, 4)`` bool, True where ``target`` is observed (None: everywhere)."""
        _check_view_stokes(pred, target, mask)
        pred = pred.detach().double().cpu()
        z = -ray_directions.detach().double().cpu()  # propagation directions
        if mask is None:
            mask = torch.ones(target.shape, dtype=torch.bool)
        mask = mask.detach().cpu()
        # unobserved targets (any value, NaN included) are replaced by the prediction
        target = torch.where(mask, target.detach().double().cpu(), pred)
        err = pred - target
        self.sq += (err**2).sum(dim=(0, 1, 2))
        self.counts += mask.sum(dim=(0, 1, 2))
        self.views += 1
        h, w, c, _ = pred.shape
        lin_ok = mask[..., 1] & mask[..., 2]  # (H, W, C): s1 and s2 observed
        err_lin = torch.where(lin_ok, (err[..., 1:3] ** 2).sum(-1), 0.0)  # (H, W, C)
        gt_lin = torch.where(lin_ok, (target[..., 1:3] ** 2).sum(-1), 0.0)
        pixel_ok = lin_ok.all(-1)  # (H, W): usable in jump pairs
        elevation = torch.asin(z[..., 2].clamp(-1, 1))
        azimuth = torch.atan2(z[..., 1], z[..., 0])
        for name, st in self.sets.items():
            if name == "duff_plane":
                band = elevation.abs() < self.band
                upper = z[..., 2] >= 0
            else:
                band = (0.5 * math.pi - elevation.abs()) < self.band
                upper = None
            st.band_sq += float(err_lin[band].sum()) / 2
            st.band_n += int(lin_ok[band].sum())
            st.out_sq += float(err_lin[~band].sum()) / 2
            st.out_n += int(lin_ok[~band].sum())
            st.gt_band_sq += float(gt_lin[band].sum())
            for dim in (0, 1):
                n = (h, w)[dim]
                if n < 2:
                    continue
                a = [slice(None)] * 2
                b = [slice(None)] * 2
                a[dim] = slice(0, n - 1)
                b[dim] = slice(1, n)
                a, b = tuple(a), tuple(b)
                if upper is not None:
                    straddle = upper[a] != upper[b]
                else:
                    dphi = (azimuth[a] - azimuth[b]).abs()
                    dphi = torch.minimum(dphi, 2 * math.pi - dphi)
                    straddle = dphi > 0.5 * math.pi
                away = _pair_masks(straddle, dim)
                pair_ok = pixel_ok[a] & pixel_ok[b]
                straddle, away = straddle & pair_ok, away & pair_ok
                step = (pred[a][..., 1:3] - pred[b][..., 1:3]).norm(dim=-1).mean(-1)
                gt_step = (target[a][..., 1:3] - target[b][..., 1:3]).norm(dim=-1).mean(-1)
                st.seam_sum += float(step[straddle].sum())
                st.seam_n += int(straddle.sum())
                st.away_sum += float(step[away].sum())
                st.away_n += int(away.sum())
                st.gt_seam_sum += float(gt_step[straddle].sum())
                st.gt_away_sum += float(gt_step[away].sum())

    def set_metrics(self, name: str) -> dict:
        """Band and jump metrics of one singular set (see the module docstring)."""
        st = self.sets[name]
        out: dict = {
            "band_rmse": math.sqrt(st.band_sq / st.band_n) if st.band_n else None,
            "outside_rmse": math.sqrt(st.out_sq / st.out_n) if st.out_n else None,
            "band_pixels": st.band_n,
            "jump_score": None,
            "jump_excess": None,
            "gt_jump_score": None,
            "gt_jump_excess": None,
            "straddling_pairs": st.seam_n,
        }
        if st.seam_n and st.away_n:
            seam, away = st.seam_sum / st.seam_n, st.away_sum / st.away_n
            gt_seam, gt_away = st.gt_seam_sum / st.seam_n, st.gt_away_sum / st.away_n
            gt_rms = math.sqrt(st.gt_band_sq / st.band_n) if st.band_n else 0.0
            out["jump_score"] = seam / away if away > 0 else None
            out["gt_jump_score"] = gt_seam / gt_away if gt_away > 0 else None
            if gt_rms > 0:
                out["jump_excess"] = (seam - away) / gt_rms
                out["gt_jump_excess"] = (gt_seam - gt_away) / gt_rms
        return out

    def result(self, singular: str = "duff_plane") -> dict:
        """Metrics dict: the image metrics, the band metrics of ``singular`` at the top
        level, and every set's under ``bands``."""
        if not self.views:
            raise ValueError("MetricAccumulator.result: no views were added")
        n = self.counts.tolist()
        mse = [float(sq) / k if k else None for sq, k in zip(self.sq.tolist(), n, strict=True)]

        def rmse(k: int) -> float | None:
            return None if mse[k] is None else math.sqrt(mse[k])

        total = sum(n)
        out = {
            "s0_psnr": None if mse[0] is None else psnr(mse[0]),
            "s1_rmse": rmse(1),
            "s2_rmse": rmse(2),
            "s3_rmse": rmse(3),
            "s1_psnr": None if mse[1] is None else psnr(mse[1]),
            "s2_psnr": None if mse[2] is None else psnr(mse[2]),
            "stokes_psnr": psnr(float(self.sq.sum()) / total) if total else None,
            **{f"s{k}_observed": n[k] > 0 for k in range(4)},
            "singular_set": singular,
        }
        bands = {name: self.set_metrics(name) for name in SINGULAR_SETS}
        top = bands[singular]
        for key in (
            "band_rmse",
            "outside_rmse",
            "jump_score",
            "jump_excess",
            "gt_jump_score",
            "gt_jump_excess",
        ):
            out[key] = top[key]
        out["bands"] = bands
        return out


class ObjectAccumulator:
    """The metrics inside views' object masks (the module docstring's ``*_object`` keys),
    summed view by view; :meth:`result` is ``{}`` when no view was added."""

    def __init__(self) -> None:
        self.sq = torch.zeros(3, dtype=torch.float64)  # s0, s1, s2
        self.counts = torch.zeros(3, dtype=torch.int64)
        self.views = 0
        self.aolp_sum = 0.0  # degrees
        self.aolp_n = 0
        self.reference_views = 0
        self.reference_sum = 0.0
        self.reference_n = 0

    @torch.no_grad()
    def add(
        self,
        pred: torch.Tensor,
        target: torch.Tensor,
        object_mask: torch.Tensor,
        mask: torch.Tensor | None = None,
        reference_aolp: torch.Tensor | None = None,
    ) -> None:
        """One view: ``pred``, ``target`` ``(H, W, C, 4)`` camera-frame Stokes,
        ``object_mask`` ``(H, W)`` bool, ``mask`` ``(H, W, C, 4)`` bool (True where ``target``
        is observed; None: everywhere), ``reference_aolp`` ``(H, W)`` radians in the same
        camera frames (or None)."""
        _check_view_stokes(pred, target, mask)
        hw = tuple(target.shape[:2])
        if tuple(object_mask.shape) != hw or object_mask.dtype != torch.bool:
            raise ValueError(
                f"object_mask: expected a bool tensor {hw} (H, W), got {object_mask.dtype} "
                f"{tuple(object_mask.shape)}"
            )
        if reference_aolp is not None and tuple(reference_aolp.shape) != hw:
            raise ValueError(
                f"reference_aolp: expected {hw} (H, W), got {tuple(reference_aolp.shape)}"
            )
        inside = object_mask.detach().cpu()
        # only the object's pixels are copied (N, C, 4): a view's full image is not doubled
        p = pred.detach().cpu()[inside].double()
        seen = (
            torch.ones(p.shape, dtype=torch.bool) if mask is None else mask.detach().cpu()[inside]
        )
        # unobserved targets (any value, NaN included) are replaced by the prediction
        t = torch.where(seen, target.detach().cpu()[inside].double(), p)
        self.sq += ((p - t)[..., :3] ** 2).sum(dim=(0, 1))
        self.counts += seen[..., :3].sum(dim=(0, 1))
        self.views += 1
        # AoLP and DoLP of a pixel: those of its Stokes summed over its colour channels, on
        # the pixels whose s0, s1, s2 are observed in every channel
        p_sum, t_sum = p.sum(dim=1), t.sum(dim=1)  # (N, 4)
        scored = seen[..., :3].all(dim=2).all(dim=1)
        scored &= degree_of_linear_polarization(t_sum) > AOLP_MIN_DOLP
        predicted = aolp(p_sum[scored])
        error = torch.rad2deg(aolp_distance(predicted, aolp(t_sum[scored])))
        self.aolp_sum += float(error.sum())
        self.aolp_n += int(scored.sum())
        if reference_aolp is not None:
            reference = reference_aolp.detach().cpu()[inside].double()[scored]
            self.reference_views += 1
            self.reference_sum += float(torch.rad2deg(aolp_distance(predicted, reference)).sum())
            self.reference_n += int(scored.sum())

    def result(self) -> dict:
        """``s0_psnr_object``, ``s1_rmse_object``, ``s2_rmse_object``,
        ``aolp_error_object_deg``, ``aolp_pixels_object`` and, when a view had a reference
        map, ``aolp_error_reference_deg``, ``aolp_pixels_reference`` (None where nothing
        counted); ``{}`` without views."""
        if not self.views:
            return {}
        n = self.counts.tolist()
        mse = [float(sq) / k if k else None for sq, k in zip(self.sq.tolist(), n, strict=True)]
        out: dict = {
            "s0_psnr_object": None if mse[0] is None else psnr(mse[0]),
            "s1_rmse_object": None if mse[1] is None else math.sqrt(mse[1]),
            "s2_rmse_object": None if mse[2] is None else math.sqrt(mse[2]),
            "aolp_error_object_deg": self.aolp_sum / self.aolp_n if self.aolp_n else None,
            "aolp_pixels_object": self.aolp_n,
        }
        if self.reference_views:
            n_ref = self.reference_n
            out["aolp_error_reference_deg"] = self.reference_sum / n_ref if n_ref else None
            out["aolp_pixels_reference"] = n_ref
        return out
