"""Narrow-band polarized rendering (``render.spectral``): one Stokes image per wavelength band.

Mechanism: a loop over wavelength samples inside ONE render, not Mitsuba's ``specfilm``.
Mitsuba's ``stokes`` integrator writes its Stokes channels as sRGB (it divides by the
pdf of Mitsuba's RGB wavelength sampling and applies the CIE curves), and a spectral film
develops only s0, so neither gives per-band Stokes vectors. :func:`band_stokes_integrator`
is a ``SamplingIntegrator`` written in Python that

1. draws the ray's 4 wavelengths itself (one ``sampler.next_1d()``, stratified as
   u_j = frac(u + j/4)): u_j picks band b_j = ⌊u_j K⌋ of the K bands and a wavelength
   λ_j = c_b + (u_j K − b_j − ½) · w uniform in that band's box [c_b − w/2, c_b + w/2];
2. traces the nested ``path`` integrator at those wavelengths (every spectrum of the scene —
   emitters, reflectances, conductor IORs — is evaluated at λ_j);
3. rotates the Stokes vector to the sensor's frame exactly as Mitsuba's ``stokes``
   integrator does (Mitsuba camera frame: x = d × up_cam; docs/conventions.md);
4. writes, per band b, the sums Σ_j [b_j = b] S_k(λ_j) (channels ``S<k>.<band>``) and the
   count Σ_j [b_j = b] (``W.<band>``).

The film averages both over the pixel's samples (box filter), so their ratio is the mean of
S(λ) over the wavelengths that fell into the band, each uniform in the band: a Monte-Carlo
estimate of the box-band average (1/w) ∫ S(λ) dλ over [c_b − w/2, c_b + w/2]. The ratio (not
K/4 times the sum) cancels the random number of samples per band, so a spectrally flat pixel
has no wavelength noise at all. Bands may overlap; they need not be contiguous.

:func:`rgb_stokes_preview` turns band images into linear sRGB Stokes for previews: CIE 1931
colour matching functions at the band centres (Mitsuba's tables), normalized so that a flat
spectrum has Y = 1, then XYZ → linear Rec. 709 / sRGB (Mitsuba's matrix).

Everything here needs an active Mitsuba variant (:func:`data_gen.variant.set_variant`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from nesp_s2l2.data.spectral import band_name

__all__ = ["band_stokes_integrator", "band_channels", "band_stokes", "rgb_stokes_preview"]

WAVELENGTH_SAMPLES = 4  # wavelengths per ray in Mitsuba's spectral variants


def band_channels(bands_nm: Sequence[float]) -> list[str]:
    """The integrator's output channel names: ``S0.<band> … S3.<band>, W.<band>`` per band."""
    out = []
    for c in bands_nm:
        name = band_name(c)
        out += [f"S{k}.{name}" for k in range(4)] + [f"W.{name}"]
    return out


@functools.cache
def _integrator_class(variant: str) -> type:
    """The integrator class of one Mitsuba variant (each variant has its own base class)."""
    import drjit as dr
    import mitsuba as mi

    jit = dr.is_jit_v(mi.Float)

    class BandStokesIntegrator(mi.SamplingIntegrator):
        """See the module docstring (``bands``: centres in nm, ``width``: nm)."""

        def __init__(self, bands: list[float], width: float, max_depth: int) -> None:
            super().__init__(mi.Properties())
            self.bands = [float(b) for b in bands]
            self.width = float(width)
            self.nested = mi.load_dict({"type": "path", "max_depth": int(max_depth)})

        def aov_names(self) -> list[str]:
            return band_channels(self.bands)

        def _wavelengths(self, u: Any) -> tuple[list[Any], list[Any]]:
            k = len(self.bands)
            lams, idx = [], []
            for j in range(WAVELENGTH_SAMPLES):
                uj = u + j / WAVELENGTH_SAMPLES
                uj = dr.select(uj >= 1.0, uj - 1.0, uj)
                x = uj * k
                b = dr.minimum(mi.UInt32(x), k - 1)
                if jit:
                    centre = mi.Float(self.bands[0])
                    for i, c in enumerate(self.bands[1:], start=1):
                        centre = dr.select(b == i, c, centre)
                else:
                    centre = self.bands[int(b)]
                lams.append(centre + (x - mi.Float(b) - 0.5) * self.width)
                idx.append(b)
            return lams, idx

        def sample(self, scene, sampler, ray, medium=None, active=True):  # noqa: ANN001
            lams, idx = self._wavelengths(sampler.next_1d(active))
            traced = mi.RayDifferential3f(ray)
            traced.wavelengths = mi.UnpolarizedSpectrum(*lams)
            spec, valid, _ = self.nested.sample(scene, sampler, traced, medium, active)
            # As Mitsuba's stokes integrator: from the implicit Stokes basis of the ray to
            # the sensor's x-axis d × up_cam.
            sensor = scene.sensors()[0]
            current = mi.mueller.stokes_basis(-ray.d)
            vertical = sensor.world_transform() @ mi.Vector3f(0.0, 1.0, 0.0)
            target = dr.cross(ray.d, vertical)
            spec = mi.mueller.rotate_stokes_basis(-ray.d, current, target) @ spec
            stokes = [spec[k, 0] for k in range(4)]  # the first column: light at the sensor
            aovs: list[Any] = []
            if jit:
                for i in range(len(self.bands)):
                    hit = [b == i for b in idx]
                    for k in range(4):
                        total = mi.Float(0.0)
                        for j in range(WAVELENGTH_SAMPLES):
                            total += dr.select(hit[j], stokes[k][j], 0.0)
                        aovs.append(total)
                    count = mi.Float(0.0)
                    for j in range(WAVELENGTH_SAMPLES):
                        count += dr.select(hit[j], 1.0, 0.0)
                    aovs.append(count)
            else:  # scalar: plain Python indexing, no per-band selects
                sums = np.zeros((len(self.bands), 5))
                for j in range(WAVELENGTH_SAMPLES):
                    row = sums[int(idx[j])]
                    row[:4] += [float(stokes[k][j]) for k in range(4)]
                    row[4] += 1.0
                aovs = [float(v) for v in sums.reshape(-1)]
            return spec, valid, aovs

    return BandStokesIntegrator


def band_stokes_integrator(bands_nm: Sequence[float], bandwidth_nm: float, max_depth: int) -> Any:
    """The narrow-band Stokes integrator over ``path`` (``max_depth``) for a scene dict's
    ``integrator`` entry (module docstring); needs an active polarized spectral variant."""
    import mitsuba as mi

    return _integrator_class(mi.variant())(list(bands_nm), bandwidth_nm, max_depth)


def band_stokes(channels: dict[str, np.ndarray], bands_nm: Sequence[float]) -> np.ndarray:
    """``(H, W, K, 4)`` band-averaged Stokes from the film's ``{name: (H, W)}`` channels
    (``S<k>.<band>`` sums over ``W.<band>`` counts; 0 where a pixel got no sample of a band,
    which needs fewer than K/4 samples per pixel)."""
    out = []
    for c in bands_nm:
        name = band_name(c)
        count = channels[f"W.{name}"]
        inv = np.divide(1.0, count, out=np.zeros_like(count), where=count > 0)
        out.append(np.stack([channels[f"S{k}.{name}"] * inv for k in range(4)], axis=-1))
    return np.stack(out, axis=2).astype(np.float32)


def _cie_to_rgb(bands_nm: Sequence[float]) -> np.ndarray:
    """``(3, K)`` weights: band values → linear sRGB (module docstring)."""
    import mitsuba as mi

    def vec3(value: Any) -> np.ndarray:  # scalar and JIT variants alike
        return np.array(value, dtype=np.float64).reshape(3)

    cmf = np.stack([vec3(mi.cie1931_xyz(float(b))) for b in bands_nm], axis=1)  # (3, K)
    cmf /= cmf[1].sum()  # a flat spectrum has Y = 1
    xyz_to_rgb = np.stack(
        [vec3(mi.xyz_to_srgb(mi.Color3f(*map(float, e)))) for e in np.eye(3)], axis=1
    )
    return xyz_to_rgb @ cmf


def rgb_stokes_preview(stokes: np.ndarray, bands_nm: Sequence[float]) -> np.ndarray:
    """``(H, W, 3, 4)`` linear sRGB Stokes of a band image ``(H, W, K, 4)`` (CIE 1931 at the
    band centres; each Stokes component converted like an intensity, module docstring)."""
    weights = _cie_to_rgb(bands_nm)  # (3, K)
    return np.einsum("ck,hwks->hwcs", weights, np.asarray(stokes, np.float64)).astype(np.float32)
