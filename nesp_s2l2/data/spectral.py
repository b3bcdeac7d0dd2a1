"""Wavelength bands of spectral datasets: names, units, and picking bands out of a dataset.

A spectral dataset has one colour channel per wavelength band, named by its centre in
nanometres (``"450"``, ``"455.5"``: :func:`band_name`), NeSpoF's layout of one folder per
wavelength. Every wavelength in the project is in **nanometres**; values that look like
micrometres (0.45) or metres (4.5e-7) are refused with an error that names them, so a band
list in mixed units cannot slip through (:func:`check_wavelengths_nm`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from nesp_s2l2.data.types import PolarDataset, View

__all__ = [
    "NM_RANGE",
    "band_name",
    "check_wavelengths_nm",
    "channel_wavelengths",
    "band_indices",
    "select_bands",
]

# Wavelengths accepted as nanometres: far UV to the short-wave infrared.
NM_RANGE = (200.0, 2500.0)


def band_name(nm: float) -> str:
    """Channel / folder name of a band centre: ``450.0`` → ``"450"``, ``455.5`` → ``"455.5"``."""
    return f"{float(nm):g}"


def _unit_hint(value: float) -> str:
    if 0 < value < 1e-4:
        return f" ({value:g} looks like metres: {value * 1e9:g} nm?)"
    if 0 < value < 10:
        return f" ({value:g} looks like micrometres: {value * 1e3:g} nm?)"
    return ""


def check_wavelengths_nm(values: Sequence[float], where: str) -> list[float]:
    """``values`` as floats, each a finite wavelength in nanometres within :data:`NM_RANGE`.

    Raises:
        ValueError: naming ``where``, the index and the value; when the list mixes nanometres
            with values that look like micrometres or metres, the message says so.
    """
    out: list[float] = []
    bad: list[tuple[int, float]] = []
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{where}[{i}] = {v!r}: expected a finite wavelength in nm")
        v = float(v)
        out.append(v)
        if not NM_RANGE[0] <= v <= NM_RANGE[1]:
            bad.append((i, v))
    if bad:
        i, v = bad[0]
        mixed = len(bad) < len(out)
        what = "mixes units: " if mixed else ""
        raise ValueError(
            f"{where}[{i}] = {v:g}: {what}every wavelength must be in nanometres "
            f"({NM_RANGE[0]:g}-{NM_RANGE[1]:g} nm){_unit_hint(v)}; got {out}"
        )
    return out


def channel_wavelengths(channels: Sequence[str], where: str) -> list[float] | None:
    """The band centres (nm) of a dataset's colour channels when every channel is a number
    (a spectral dataset), else None (R, G, B; mono). Units are checked
    (:func:`check_wavelengths_nm`)."""
    values = []
    for c in channels:
        try:
            values.append(float(c))
        except ValueError:
            return None
    return check_wavelengths_nm(values, where) if values else None


def band_indices(
    available: Sequence[float], wanted: Sequence[float], where: str, tol: float = 1e-6
) -> list[int]:
    """Index in ``available`` of each band of ``wanted`` (nm, matched to ``tol``).

    Raises:
        ValueError: naming ``where`` and the first band of ``wanted`` that is not available.
    """
    wanted = check_wavelengths_nm(list(wanted), where)
    out = []
    for i, w in enumerate(wanted):
        hits = [j for j, a in enumerate(available) if abs(a - w) <= tol]
        if not hits:
            raise ValueError(
                f"{where}[{i}] = {w:g} nm is not a band of the dataset (bands: "
                f"{[float(f'{a:g}') for a in available]})"
            )
        out.append(hits[0])
    return out


def _view_channels(view: View, idx: list[int]) -> View:
    if view.stokes is None:
        return view
    mask = None if view.mask is None else view.mask[:, :, idx]
    return dataclasses.replace(view, stokes=view.stokes[:, :, idx], mask=mask)


def select_bands(dataset: PolarDataset, bands_nm: Sequence[float], where: str) -> PolarDataset:
    """``dataset`` with only the colour channels of ``bands_nm`` (in that order).

    Raises:
        ValueError: the dataset is not spectral, or a band is not one of its bands.
    """
    if dataset.wavelengths_nm is None:
        raise ValueError(
            f"{where}: {dataset.root} is not a spectral dataset (channels {dataset.channels}; "
            "a spectral dataset has one channel per wavelength, named in nm)"
        )
    idx = band_indices(dataset.wavelengths_nm, bands_nm, where)
    splits = {s: [_view_channels(v, idx) for v in views] for s, views in dataset.splits.items()}
    return dataclasses.replace(
        dataset,
        channels=[dataset.channels[i] for i in idx],
        splits=splits,
        wavelengths_nm=[dataset.wavelengths_nm[i] for i in idx],
    )
