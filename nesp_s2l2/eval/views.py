"""Render whole views with a trained model and score them (:mod:`nesp_s2l2.eval.metrics`).

A spectral model (``model.spectral``) renders at the wavelengths it is given (nm; any in its
trained range, others with ``extrapolate``): its images have one channel per wavelength, in
that order, like a band-as-channel model's images of the same bands.
"""

from __future__ import annotations

import torch

from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.types import View
from nesp_s2l2.eval.metrics import MetricAccumulator
from nesp_s2l2.eval.seam_limit import SeamLimitAccumulator, SeamProbes, seam_probes
from nesp_s2l2.fields.heads import singular_set
from nesp_s2l2.model.pipeline import PolarRadianceModel

__all__ = ["render_view", "render_probes", "evaluate_views", "ViewScorer"]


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


@torch.no_grad()
def render_view(
    model: PolarRadianceModel,
    view: View,
    chunk: int = 16384,
    device: torch.device | str = "cpu",
    *,
    wavelengths_nm: list[float] | None = None,
    extrapolate: bool = False,
) -> dict[str, torch.Tensor]:
    """Render one view (rays at the pixel centres, no jitter); a spectral model at
    ``wavelengths_nm`` (outside its trained range only with ``extrapolate``).

    Returns (CPU tensors, row 0 at the top):
        ``stokes`` ``(H, W, C, 4)`` camera-frame Stokes, ``linear`` ``(H, W, K)`` the
        composited head quantity (S2L2 values for the s2l2 head), ``opacity`` ``(H, W)``,
        ``directions`` ``(H, W, 3)`` camera ray directions, ``frames`` ``(H, W, 3, 3)``.
    """
    lam = _wavelength_input(model, wavelengths_nm, extrapolate)
    was_training = model.training
    model.eval()
    rays = view_rays(view)
    outs, lins, opac = [], [], []
    for i in range(0, len(rays), chunk):
        b = rays.index(slice(i, i + chunk)).to(device)
        wl = None if lam is None else lam.to(device).expand(len(b), -1)
        stokes, stats = model(b.origins, b.directions, b.camera_frames, False, None, wl)
        outs.append(stokes.cpu())
        lins.append(stats["linear"].cpu())
        opac.append(stats["opacity"].cpu())
    model.train(was_training)
    h, w = view.height, view.width
    return {
        "stokes": torch.cat(outs).reshape(h, w, *outs[0].shape[1:]),
        "linear": torch.cat(lins).reshape(h, w, -1),
        "opacity": torch.cat(opac).reshape(h, w),
        "directions": rays.directions.reshape(h, w, 3),
        "frames": rays.camera_frames.reshape(h, w, 3, 3),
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
    for i in range(0, len(probes), chunk):
        o = probes.origins[i : i + chunk].to(device)
        d = probes.directions[i : i + chunk].to(device)
        f = probes.camera_frames[i : i + chunk].to(device)
        wl = None if lam is None else lam.to(device).expand(len(o), -1)
        stokes, _ = model(o, d, f, False, None, wl)
        outs.append(stokes.cpu())
    model.train(was_training)
    return torch.cat(outs)


class ViewScorer:
    """Metrics of predicted Stokes images against views' ground truth (:mod:`.metrics`),
    pooled and, with ``channel_names``, per channel (``per_channel``: ``{name: metrics}``).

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

    def add_probes(self, probes: SeamProbes, stokes: torch.Tensor) -> None:
        """One view's seam-limit probes and the prediction on them ``(2K, C, 4)``."""
        self.limit.add(probes, stokes)

    def result(self) -> dict:
        out = self.pooled.result(self.singular)
        outside = out["bands"]["duff_plane"]["outside_rmse"]
        out.update(self.limit.result(outside))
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
    on_view=None,
    *,
    wavelengths_nm: list[float] | None = None,
    extrapolate: bool = False,
    channel_names: list[str] | None = None,
) -> dict:
    """Metrics over ``views`` (each must have ``stokes``; only the entries its ``mask`` marks
    observed count); ``on_view(view, rendered)`` is called after each view is rendered (e.g.
    to write images). A spectral model renders at ``wavelengths_nm``, one per channel of the
    views' images. With ``channel_names`` (one per channel) the result also holds
    ``per_channel``: ``{name: metrics of that channel alone}`` (e.g. per wavelength band)."""
    scorer = ViewScorer(singular_set(model.head.name), band_degrees, channel_names)
    for view in views:
        if view.stokes is None:
            raise ValueError(f"view {view.name!r} has no ground-truth image to evaluate against")
        out = render_view(
            model, view, chunk, device, wavelengths_nm=wavelengths_nm, extrapolate=extrapolate
        )
        scorer.add(view, out["stokes"], out["directions"])
        probes = seam_probes(view)
        if probes is not None:
            pred = render_probes(
                model, probes, chunk, device, wavelengths_nm=wavelengths_nm, extrapolate=extrapolate
            )
            scorer.add_probes(probes, pred)
        if on_view is not None:
            on_view(view, out)
    return scorer.result()
