"""Render whole views with a trained model and score them (:mod:`nesp_s2l2.eval.metrics`).

A view renders at its full resolution in chunks of ``chunk`` rays (``eval.chunk``, nesp-render's
``--chunk``): each chunk's rays are made for its pixels only
(:class:`nesp_s2l2.data.rays.SplitRays`) and its outputs written into the view's images, so
what is held is the images and one chunk's rays and samples. A progress bar counts the rays
(``progress``; None: on a terminal only); :func:`evaluate_views` reports the wall seconds per
view (``seconds_per_view``, ``view_seconds``).

A spectral model (``model.spectral``) renders at the wavelengths it is given (nm; any in its
trained range, others with ``extrapolate``): its images have one channel per wavelength, in
that order, like a band-as-channel model's images of the same bands.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import torch
from tqdm import tqdm

from nesp_s2l2.data.rays import SplitRays
from nesp_s2l2.data.types import View
from nesp_s2l2.eval.metrics import MetricAccumulator, ObjectAccumulator
from nesp_s2l2.eval.seam_limit import SeamLimitAccumulator, SeamProbes, seam_probes
from nesp_s2l2.fields.heads import singular_set
from nesp_s2l2.model.pipeline import PolarRadianceModel

__all__ = ["render_view", "render_probes", "render_bar", "evaluate_views", "ViewScorer"]


def _wavelength_input(
    model: PolarRadianceModel, wavelengths_nm: list[float] | None, extrapolate: bool
) -> torch.Tensor | None:
    """``(m,)`` float tensor of the wavelengths a spectral model renders at (checked), or
    None for a band-as-channel model (which takes none)."""
    if not model.spectral:
        if wavelengths_nm is not None:
            model.check_wavelengths(wavelengths_nm)  # raises: the model has no such input
        return None
    if not wavelengths_nm:
        raise ValueError("wavelengths_nm: a spectral model renders at given wavelengths (nm)")
    model.check_wavelengths(wavelengths_nm, extrapolate)
    return torch.tensor([float(w) for w in wavelengths_nm], dtype=torch.float32)


def render_bar(views: list[View], progress: bool | None, desc: str = "render") -> tqdm:
    """A tqdm bar counting the rays of ``views`` (``progress`` None: shown on a terminal
    only, False: hidden)."""
    total = sum(v.width * v.height for v in views)
    return tqdm(
        total=total,
        desc=desc,
        unit="ray",
        unit_scale=True,
        disable=None if progress is None else not progress,
        leave=False,
        dynamic_ncols=True,
    )


@torch.no_grad()
def render_view(
    model: PolarRadianceModel,
    view: View,
    chunk: int = 16384,
    device: torch.device | str = "cpu",
    *,
    wavelengths_nm: list[float] | None = None,
    extrapolate: bool = False,
    progress: bool | None = False,
    bar: tqdm | None = None,
) -> dict[str, torch.Tensor]:
    """Render one view at its full resolution (rays at the pixel centres, no jitter), in
    chunks of ``chunk`` rays made for each chunk's pixels only; a spectral model at
    ``wavelengths_nm`` (outside its trained range only with ``extrapolate``). ``progress``
    shows a bar of its rays (None: on a terminal only); ``bar``: advance this one instead.

    Returns (CPU tensors, row 0 at the top):
        ``stokes`` ``(H, W, C, 4)`` camera-frame Stokes, ``linear`` ``(H, W, K)`` the
        composited head quantity (S2L2 values for the s2l2 head), ``opacity`` ``(H, W)``,
        ``directions`` ``(H, W, 3)`` camera ray directions, ``frames`` ``(H, W, 3, 3)``.
    """
    if chunk < 1:
        raise ValueError(f"chunk: rays rendered at once must be >= 1, got {chunk}")
    lam = _wavelength_input(model, wavelengths_nm, extrapolate)
    was_training = model.training
    model.eval()
    rays = SplitRays([view], name=view.name)
    h, w = view.height, view.width
    n = h * w
    own_bar = bar is None
    if own_bar:
        bar = render_bar([view], progress, f"render {view.name}")
    directions = torch.empty(n, 3)
    frames = torch.empty(n, 3, 3)
    out: dict[str, torch.Tensor] = {}
    try:
        for i in range(0, n, chunk):
            b = rays.index(slice(i, i + chunk), targets=False)
            j = i + len(b)
            directions[i:j], frames[i:j] = b.directions, b.camera_frames
            b = b.to(device)
            wl = None if lam is None else lam.to(device).expand(len(b), -1)
            stokes, stats = model(b.origins, b.directions, b.camera_frames, False, None, wl)
            parts = {"stokes": stokes, "linear": stats["linear"], "opacity": stats["opacity"]}
            for key, value in parts.items():
                if key not in out:  # the shapes are known from the first chunk
                    out[key] = torch.empty((n, *value.shape[1:]), dtype=value.dtype)
                out[key][i:j] = value.cpu()
            bar.update(j - i)
    finally:
        model.train(was_training)
        if own_bar:
            bar.close()
    return {
        "stokes": out["stokes"].reshape(h, w, *out["stokes"].shape[1:]),
        "linear": out["linear"].reshape(h, w, -1),
        "opacity": out["opacity"].reshape(h, w),
        "directions": directions.reshape(h, w, 3),
        "frames": frames.reshape(h, w, 3, 3),
    }


@torch.no_grad()
def render_probes(
    model: PolarRadianceModel,
    probes: SeamProbes,
    chunk: int = 16384,
    device: torch.device | str = "cpu",
    *,
    wavelengths_nm: list[float] | None = None,
    extrapolate: bool = False,
) -> torch.Tensor:
    """``(2K, C, 4)`` camera-frame Stokes of the seam-limit probe rays
    (:mod:`nesp_s2l2.eval.seam_limit`), rendered like :func:`render_view`'s pixels."""
    lam = _wavelength_input(model, wavelengths_nm, extrapolate)
    was_training = model.training
    model.eval()
    outs = []
    try:
        for i in range(0, len(probes), chunk):
            o = probes.origins[i : i + chunk].to(device)
            d = probes.directions[i : i + chunk].to(device)
            f = probes.camera_frames[i : i + chunk].to(device)
            wl = None if lam is None else lam.to(device).expand(len(o), -1)
            stokes, _ = model(o, d, f, False, None, wl)
            outs.append(stokes.cpu())
    finally:
        model.train(was_training)
    return torch.cat(outs)


class ViewScorer:
    """Metrics of predicted Stokes images against views' ground truth (:mod:`.metrics`),
    pooled and, with ``channel_names``, per channel (``per_channel``: ``{name: metrics}``);
    views with an ``object_mask`` add the metrics inside it (``s0_psnr_object`` …, the AoLP
    errors against the measured AoLP and a ``reference_aolp``:
    :class:`~nesp_s2l2.eval.metrics.ObjectAccumulator`), absent when no view has one.

    Args:
        singular: the singular set of the band metrics (``singular_set(head)``).
        band_degrees: half-width of the singular bands.
        channel_names: one name per channel of the images (e.g. the wavelength bands).
    """

    def __init__(
        self,
        singular: str = "duff_plane",
        band_degrees: float = 2.0,
        channel_names: list[str] | None = None,
    ) -> None:
        self.singular = singular
        self.channel_names = None if channel_names is None else list(channel_names)
        self.pooled = MetricAccumulator(band_degrees)
        self.per = [MetricAccumulator(band_degrees) for _ in self.channel_names or []]
        self.limit = SeamLimitAccumulator()
        self.object = ObjectAccumulator()

    def add(self, view: View, stokes: torch.Tensor, directions: torch.Tensor) -> None:
        """One view's prediction ``stokes`` ``(H, W, C, 4)`` (camera frames), its camera ray
        ``directions`` ``(H, W, 3)``; only the entries ``view.mask`` marks observed count."""
        if view.stokes is None:
            raise ValueError(f"view {view.name!r} has no ground-truth image to evaluate against")
        target = torch.as_tensor(view.stokes, dtype=torch.float32)
        if stokes.shape != target.shape:
            raise ValueError(
                f"view {view.name!r}: rendered {tuple(stokes.shape)}, its image is "
                f"{tuple(target.shape)} (H, W, C, 4): one wavelength per channel needed"
            )
        if self.channel_names is not None and len(self.channel_names) != target.shape[2]:
            raise ValueError(f"channel_names: {self.channel_names} for {target.shape[2]} channels")
        self.pooled.add(stokes, target, directions, view.mask)
        for c, acc in enumerate(self.per):
            mask = None if view.mask is None else view.mask[:, :, c : c + 1]
            acc.add(stokes[:, :, c : c + 1], target[:, :, c : c + 1], directions, mask)
        if view.object_mask is not None:
            self.object.add(stokes, target, view.object_mask, view.mask, view.reference_aolp)

    def add_probes(self, probes: SeamProbes, stokes: torch.Tensor) -> None:
        """One view's seam-limit probes and the prediction on them ``(2K, C, 4)``."""
        self.limit.add(probes, stokes)

    def result(self) -> dict:
        out = self.pooled.result(self.singular)
        outside = out["bands"]["duff_plane"]["outside_rmse"]
        out.update(self.limit.result(outside))
        out.update(self.object.result())
        if self.channel_names is not None:
            out["per_channel"] = {
                name: acc.result(self.singular)
                for name, acc in zip(self.channel_names, self.per, strict=True)
            }
        return out


def evaluate_views(
    model: PolarRadianceModel,
    views: list[View],
    chunk: int = 16384,
    band_degrees: float = 2.0,
    device: torch.device | str = "cpu",
    on_view: Callable[[View, dict[str, torch.Tensor]], None] | None = None,
    *,
    wavelengths_nm: list[float] | None = None,
    extrapolate: bool = False,
    channel_names: list[str] | None = None,
    progress: bool | None = None,
) -> dict:
    """Metrics over ``views`` (each must have ``stokes``; only the entries its ``mask`` marks
    observed count); ``on_view(view, rendered)`` is called after each view is rendered (e.g.
    to write images), and the view's renders are dropped after it. A spectral model renders
    at ``wavelengths_nm``, one per channel of the views' images. With ``channel_names`` (one
    per channel) the result also holds ``per_channel``: ``{name: metrics of that channel
    alone}`` (e.g. per wavelength band). The result also holds ``seconds_per_view`` (mean wall
    seconds to render one full view; scoring and the seam-limit probes excluded) and
    ``view_seconds`` (each view's). Views with an ``object_mask`` add the metrics inside it
    (``s0_psnr_object``, ``s1_rmse_object``, ``s2_rmse_object``, ``aolp_error_object_deg``,
    ``aolp_pixels_object`` and, with a ``reference_aolp``, ``aolp_error_reference_deg``,
    ``aolp_pixels_reference``: :class:`nesp_s2l2.eval.metrics.ObjectAccumulator`);
    ``progress`` shows one bar over all views' rays (None: on a terminal only)."""
    scorer = ViewScorer(singular_set(model.head.name), band_degrees, channel_names)
    for view in views:
        if view.stokes is None:
            raise ValueError(f"view {view.name!r} has no ground-truth image to evaluate against")
    seconds: list[float] = []
    bar = render_bar(views, progress, f"render {len(views)} view(s)")
    try:
        for view in views:
            t0 = time.perf_counter()
            out = render_view(
                model,
                view,
                chunk,
                device,
                wavelengths_nm=wavelengths_nm,
                extrapolate=extrapolate,
                bar=bar,
            )
            seconds.append(time.perf_counter() - t0)
            bar.set_postfix(s_per_view=f"{sum(seconds) / len(seconds):.2f}")
            scorer.add(view, out["stokes"], out["directions"])
            if on_view is not None:
                on_view(view, out)
            del out
            probes = seam_probes(view)
            if probes is not None:
                pred = render_probes(
                    model,
                    probes,
                    chunk,
                    device,
                    wavelengths_nm=wavelengths_nm,
                    extrapolate=extrapolate,
                )
                scorer.add_probes(probes, pred)
    finally:
        bar.close()
    result = scorer.result()
    result["seconds_per_view"] = sum(seconds) / len(seconds) if seconds else None
    result["view_seconds"] = seconds
    return result
