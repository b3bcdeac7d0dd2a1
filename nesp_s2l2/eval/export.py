"""Write renders of a trained run: per-view EXR (Mitsuba channel names), PNGs, orbit GIF.

Per view ``<name>``:

- ``<name>.exr`` — camera-frame Stokes, channels ``S0.R … S3.B`` (as Mitsuba's ``stokes``
  integrator); with ``s2l2_channels`` also ``S2L2_00.R … S2L2_11.B``: the composited S2L2
  values for the ``s2l2`` head, ``to_s2l2`` of the rendered camera-frame Stokes otherwise;
- ``<name>_s0.png``, ``_dop.png``, ``_aolp.png``, ``_s1.png``, ``_s2.png`` (s1/s2 over s0,
  diverging colormap);
- ``<name>_panel.png`` — prediction (top) over ground truth (bottom), s0 | DoP | AoLP | s1 | s2.

Views render at their full resolution in chunks of ``chunk`` rays with a progress bar of the
rays (``progress``; None: on a terminal only; :mod:`nesp_s2l2.eval.views`); ``metrics.json``
holds the wall seconds per view (``seconds_per_view``, ``view_seconds``). PNGs are magnified
by 256 // the image's longer side, 4× at most (:func:`png_upscale`: 64-pixel views 4×, views
from 256 pixels on not at all).

A spectral model renders at given wavelengths (default: those it was trained at); its EXR
channels are named by them (``S0.455`` …, nm). Metrics need the ground truth: they are
computed when the dataset has a band at every wavelength rendered, else only images are
written. PNGs of a spectral image show the mean over its bands.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import torch

from nesp_s2l2 import viz
from nesp_s2l2.data.poses import look_at
from nesp_s2l2.data.spectral import band_indices, band_name, select_bands
from nesp_s2l2.data.types import PolarDataset, View
from nesp_s2l2.eval.views import evaluate_views, render_bar, render_view
from nesp_s2l2.io.atomic import write_json_atomic
from nesp_s2l2.io.exr import write_stokes_exr
from nesp_s2l2.model.pipeline import PolarRadianceModel
from nesp_s2l2.s2l2 import to_s2l2

__all__ = [
    "write_view",
    "render_split",
    "orbit_views",
    "render_orbit",
    "render_wavelengths",
    "png_upscale",
]


def render_wavelengths(
    model: PolarRadianceModel, wavelengths_nm: list[float] | None
) -> list[float] | None:
    """The wavelengths a model renders at: ``wavelengths_nm``, or a spectral model's training
    wavelengths when None; None for a band-as-channel model (ValueError if some are given)."""
    if not model.spectral:
        if wavelengths_nm is not None:
            model.check_wavelengths(wavelengths_nm)  # raises, naming the values
        return None
    if wavelengths_nm is None:
        return [float(w) for w in model.trained_wavelengths_nm.tolist()]
    return [float(w) for w in wavelengths_nm]


def _has_bands(dataset: PolarDataset, wavelengths_nm: list[float]) -> bool:
    try:
        band_indices(dataset.wavelengths_nm or [], wavelengths_nm, "wavelengths")
    except ValueError:
        return False
    return True


def png_upscale(width: int, height: int) -> int:
    """The PNG magnification of a ``width × height`` image: 256 // its longer side, between
    1 and 4 (4 up to 64 pixels, 1 from 256 on)."""
    return max(1, min(4, 256 // max(width, height, 1)))


def write_view(
    out_dir: Path,
    view: View,
    rendered: dict,
    channels: list[str],
    head: str,
    s2l2_channels: bool = False,
    upscale: int | None = None,
) -> None:
    """EXR + PNGs of one rendered view (see the module docstring); ``upscale``: the PNGs'
    magnification (default :func:`png_upscale`)."""
    if upscale is None:
        upscale = png_upscale(view.width, view.height)
    stokes = rendered["stokes"]
    extra = None
    if s2l2_channels:
        if head == "s2l2":
            r = rendered["linear"].unflatten(-1, (len(channels), 12))
        else:
            r = to_s2l2(stokes, rendered["frames"].unsqueeze(-3), validate=False)
        extra = {
            f"S2L2_{k:02d}.{c}": r[:, :, ci, k].numpy()
            for ci, c in enumerate(channels)
            for k in range(12)
        }
    write_stokes_exr(out_dir / f"{view.name}.exr", stokes.numpy(), channels, extra=extra)
    arr = stokes.numpy()
    images = {
        "s0": viz.s0_image(arr),
        "dop": viz.dop_image(arr),
        "aolp": viz.aolp_image(arr),
        "s1": viz.component_image(arr, 1),
        "s2": viz.component_image(arr, 2),
    }
    for key, im in images.items():
        viz.save_png(out_dir / f"{view.name}_{key}.png", im.repeat(upscale, 0).repeat(upscale, 1))
    panel = viz.stokes_panel(arr, upscale=upscale)
    if view.stokes is not None:
        gt = viz.stokes_panel(np.asarray(view.stokes, dtype=np.float32), upscale=upscale)
        panel = np.concatenate((panel, np.full((4, panel.shape[1], 3), 255, np.uint8), gt), 0)
    viz.save_png(out_dir / f"{view.name}_panel.png", panel)


def render_split(
    model: PolarRadianceModel,
    dataset: PolarDataset,
    split: str,
    out_dir: str | Path,
    chunk: int = 16384,
    band_degrees: float = 2.0,
    s2l2_channels: bool = False,
    device: torch.device | str = "cpu",
    *,
    wavelengths_nm: list[float] | None = None,
    extrapolate: bool = False,
    progress: bool | None = None,
) -> dict:
    """Render every view of ``split`` at full resolution in chunks of ``chunk`` rays; write
    files and ``metrics.json`` (when the views have images; with ``seconds_per_view``).
    Returns the metrics (empty without ground truth). A spectral model renders at
    ``wavelengths_nm`` (default: its training wavelengths; outside their range only with
    ``extrapolate``); metrics, with ``per_channel`` per band, when the dataset has them all.
    ``progress``: a bar of the rendered rays (None: on a terminal only)."""
    out_dir = Path(out_dir)
    views = dataset.splits.get(split)
    if not views:
        raise ValueError(
            f"split: {split!r} has no views in {dataset.root} (has {sorted(dataset.splits)})"
        )
    head = model.head.name
    lam = render_wavelengths(model, wavelengths_nm)
    if lam is not None:
        model.check_wavelengths(lam, extrapolate)
        channels = [band_name(w) for w in lam]
        scored = _has_bands(dataset, lam)
        if scored:
            views = select_bands(dataset, lam, "wavelengths").splits[split]
        else:
            views = [dataclasses.replace(v, stokes=None, mask=None) for v in views]
    else:
        channels = dataset.channels
    per_channel = channels if (lam is not None or dataset.wavelengths_nm is not None) else None
    out_dir.mkdir(parents=True, exist_ok=True)

    def write(view: View, rendered: dict) -> None:
        write_view(out_dir, view, rendered, channels, head, s2l2_channels)

    if all(v.stokes is not None for v in views):
        metrics = evaluate_views(
            model,
            views,
            chunk,
            band_degrees,
            device,
            on_view=write,
            wavelengths_nm=lam,
            extrapolate=extrapolate,
            channel_names=per_channel,
            progress=progress,
        )
        metrics.update({"head": head, "split": split, "views": len(views)})
        if lam is not None:
            metrics["wavelengths_nm"] = lam
        write_json_atomic(out_dir / "metrics.json", metrics)
        return metrics
    with render_bar(views, progress, f"render {len(views)} view(s)") as bar:
        for view in views:
            t0 = time.perf_counter()
            rendered = render_view(
                model, view, chunk, device, wavelengths_nm=lam, extrapolate=extrapolate, bar=bar
            )
            bar.set_postfix(s_per_view=f"{time.perf_counter() - t0:.2f}")
            write(view, rendered)
            del rendered
    return {}


def _closest_point_to_axes(views: list[View]) -> torch.Tensor:
    a = torch.zeros(3, 3, dtype=torch.float64)
    b = torch.zeros(3, dtype=torch.float64)
    for v in views:
        c2w = torch.as_tensor(v.c2w, dtype=torch.float64)
        f = -c2w[:3, 2]
        p = torch.eye(3, dtype=torch.float64) - torch.outer(f, f)
        a += p
        b += p @ c2w[:3, 3]
    return torch.linalg.lstsq(a, b).solution


def orbit_views(reference: list[View], count: int, up=(0.0, 0.0, 1.0)) -> list[View]:
    """``count`` cameras on a horizontal circle around the point the ``reference`` cameras
    look at, at their mean distance and height, same image size and field of view."""
    if count < 1:
        raise ValueError(f"orbit: need at least 1 view, got {count}")
    target = _closest_point_to_axes(reference)
    pos = torch.stack([torch.as_tensor(v.c2w, dtype=torch.float64)[:3, 3] for v in reference])
    rel = pos - target
    radius = float(torch.linalg.vector_norm(rel[:, :2], dim=-1).mean())
    height = float(rel[:, 2].mean())
    ref = reference[0]
    views = []
    for i in range(count):
        az = 2 * math.pi * i / count + math.radians(10.0)
        p = target + torch.tensor(
            [radius * math.cos(az), radius * math.sin(az), height], dtype=torch.float64
        )
        views.append(
            View(f"orbit_{i:03d}", look_at(p, target, up).float(), ref.width, ref.height, ref.fov_x)
        )
    return views


def render_orbit(
    model: PolarRadianceModel,
    dataset: PolarDataset,
    count: int,
    out_dir: str | Path,
    chunk: int = 16384,
    device: torch.device | str = "cpu",
    reference_split: str = "test",
    fps: float = 10.0,
    *,
    wavelengths_nm: list[float] | None = None,
    extrapolate: bool = False,
    progress: bool | None = None,
) -> Path:
    """Render an orbit of ``count`` views; per-frame EXR/PNGs and ``orbit.gif`` (panels
    s0 | DoP | AoLP | s1 | s2). A spectral model at ``wavelengths_nm`` (default: its
    training wavelengths). ``progress``: a bar of the rendered rays (None: on a terminal
    only). Returns the GIF path."""
    out_dir = Path(out_dir)
    lam = render_wavelengths(model, wavelengths_nm)
    channels = dataset.channels if lam is None else [band_name(w) for w in lam]
    if lam is not None:
        model.check_wavelengths(lam, extrapolate)
    out_dir.mkdir(parents=True, exist_ok=True)
    ref = dataset.splits.get(reference_split) or next(iter(dataset.splits.values()))
    frames = []
    views = orbit_views(ref, count)
    with render_bar(views, progress, f"orbit of {count}") as bar:
        for view in views:
            rendered = render_view(
                model, view, chunk, device, wavelengths_nm=lam, extrapolate=extrapolate, bar=bar
            )
            write_view(out_dir, view, rendered, channels, model.head.name)
            gif_upscale = min(3, png_upscale(view.width, view.height))
            frames.append(viz.stokes_panel(rendered["stokes"].numpy(), upscale=gif_upscale))
    gif = out_dir / "orbit.gif"
    viz.write_gif(gif, frames, fps=fps)
    return gif
