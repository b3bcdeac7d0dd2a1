"""Mueller matrices of Mitsuba 3 BSDFs, in Mitsuba's own Stokes bases or in any given frames.

Frames follow docs/conventions.md: ``(..., 3, 3)``, columns x, y, z, right-handed, z the
direction in which the light PROPAGATES. Directions ``wi``, ``wo`` are ``(N, 3)`` unit vectors
in the BSDF's LOCAL shading frame (normal +z); ``wi`` points from the surface towards the
light (the direction the light comes FROM), ``wo`` towards the viewer. The returned ``M``
``(N, 4, 4)`` maps Stokes vectors of the incident light written in ``frame_in``
(z = −wi, its direction of travel) to Stokes vectors of the outgoing light in ``frame_out``
(z = wo).

How Mitsuba returns them (files followed, mitsuba-renderer/mitsuba3, 3.9):

- ``src/bsdfs/pplastic.cpp``, ``conductor.cpp``, ``dielectric.cpp``, ``roughconductor.cpp``:
  in radiance mode ``BSDF.eval(ctx, si, wo_mi)`` takes ``si.wi`` = the viewer direction
  (our ``wo``) and ``wo_mi`` = the light direction (our ``wi``); "light arrives along
  −wo_hat and leaves along +wi_hat". The matrix is rotated with ``mueller::
  rotate_mueller_basis`` so that its input basis is ``stokes_basis(−wo_hat)`` and its output
  basis ``stokes_basis(wi_hat)``.
- ``include/mitsuba/render/mueller.h``: ``stokes_basis(d) = coordinate_system(d).first``,
  and ``rotate_stokes_basis`` turns the basis right-handedly about the direction of travel
  with ``rotator`` (the rule of docs/conventions.md). A Mitsuba Stokes basis vector b for
  travel direction d is therefore our frame [b, d × b, d], and Mitsuba's bases are the
  Duff frames (:func:`nesp_s2l2.frames.duff_frame`, = ``coordinate_system``) of −wi and wo:
  ``frame_in = duff_frame(−wi)``, ``frame_out = duff_frame(wo)`` in the local frame.
- ``eval`` includes the cosine foreshortening of the LIGHT direction: it returns
  f(wi, wo) · |cos θ_wi| (pplastic: ``diffuse · InvPi · cos_theta_o`` with Mitsuba's
  ``wo`` = our ``wi``; microfacet lobes ``D G / (4 cos_theta_i)`` = f · cos θ_wi). This module
  returns exactly what ``eval`` returns, cosine included.
- Delta BSDFs (``dielectric``, ``conductor``, ``polarizer``, ``retarder``) return 0 from
  ``eval``; their matrix is the ``BSDF.sample`` weight (pdf 1 once a single lobe is enabled).
  ``dielectric`` transmission carries Mitsuba's radiance factor η_ti² (``dielectric.cpp``;
  η_ti of ``si.wi``, the viewer side), which is (n_t/n_i)² = η² for the light: L/n² is
  conserved across the interface.
  ``polarizer.cpp`` / ``retarder.cpp`` (Null lobes, light goes straight on, wo = −wi) also
  end in ``stokes_basis`` of the direction of travel on both sides.

Spectral variant: ``scalar_spectral_polarized`` evaluates 4 wavelengths at once
(``si.wavelengths``); all four are set to ``wavelength`` and channel 0 is read.
Mitsuba computes in float32, so ``M`` is float32-accurate (~1e-7 relative) although returned
as float64; the frame arithmetic here is float64.

Speed (scalar variant, one Python call per pair, measured on this project's 2-core CI box):
about 40–60 thousand ``eval`` calls per second including the conversions, i.e. ~2 s per
10⁵ direction pairs (:func:`tabulate`); the float64 frame re-expression is vectorized.

Mitsuba is imported inside the functions, after :func:`data_gen.variant.set_variant`; a
process that already runs another polarized variant keeps it only if it is
``scalar_spectral_polarized`` (these helpers need it, and switch to it otherwise).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import torch

from data_gen.variant import SCALAR_VARIANT, set_variant
from nesp_s2l2.frames import duff_frame, spin_phase

__all__ = [
    "UNIT_TOL",
    "mitsuba_frames",
    "reexpress_mueller",
    "load_bsdf",
    "bsdf_mueller",
    "delta_bsdf_mueller",
    "STUDY_BSDFS",
    "mueller_function",
]

UNIT_TOL = 1e-6  # accepted | |w| − 1 | for direction inputs
_Z_TOL = 1e-6  # accepted |z(frame) − expected| for user frames

FrameArg = np.ndarray | Callable[[np.ndarray], np.ndarray] | None
Lobe = Literal["reflection", "transmission", "null"]


def _mitsuba() -> Any:
    """Mitsuba with the scalar spectral polarized variant active (set once per process)."""
    import mitsuba as mi

    if mi.variant() != SCALAR_VARIANT:
        set_variant(SCALAR_VARIANT)
    return mi


def load_bsdf(bsdf: dict[str, Any] | Any) -> Any:
    """A loaded ``mi.BSDF`` from a plugin dict (``{"type": "pplastic", ...}``) or as is."""
    mi = _mitsuba()
    if isinstance(bsdf, dict):
        if "type" not in bsdf:
            raise ValueError("bsdf: plugin dict needs a 'type' entry")
        return mi.load_dict(bsdf)
    if not isinstance(bsdf, mi.BSDF):
        raise ValueError(f"bsdf: expected a Mitsuba plugin dict or mi.BSDF, got {type(bsdf)}")
    return bsdf


def _check_directions(name: str, w: Any, n: int | None = None) -> np.ndarray:
    arr = np.asarray(w, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (N, 3), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name}: expected {n} directions (as many as wi), got {arr.shape[0]}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: contains non-finite values")
    err = np.abs(np.linalg.norm(arr, axis=1) - 1.0)
    if arr.shape[0] and float(err.max()) > UNIT_TOL:
        k = int(err.argmax())
        raise ValueError(
            f"{name}: expected unit vectors, row {k} has norm {np.linalg.norm(arr[k]):.9g}"
        )
    return arr


def mitsuba_frames(wi: np.ndarray, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mitsuba's Stokes bases of a BSDF evaluation as our frames (local shading frame).

    Args:
        wi: ``(N, 3)`` light directions (from the surface towards the light).
        wo: ``(N, 3)`` outgoing directions.

    Returns:
        (frame_in, frame_out), ``(N, 3, 3)`` float64: ``duff_frame(−wi)``, ``duff_frame(wo)``
        (x = ``mueller::stokes_basis`` = ``coordinate_system(z).first``, y = z × x).
    """
    wi = np.asarray(wi, dtype=np.float64)
    wo = np.asarray(wo, dtype=np.float64)
    return np.asarray(duff_frame(-wi)), np.asarray(duff_frame(wo))


def _stokes_rotation(frame_from: np.ndarray, frame_to: np.ndarray) -> np.ndarray:
    """C ``(N, 4, 4)`` with s_to = C s_from for frames sharing z.

    The rule of :func:`nesp_s2l2.frames.rotate_stokes` written as a matrix: with
    p + iq = m_to · conj(m_from) (:func:`nesp_s2l2.frames.spin_phase`), c_to = c_from (p + iq)².
    """
    p, q = spin_phase(torch.from_numpy(frame_to), torch.from_numpy(frame_from))
    p, q = p.numpy(), q.numpy()
    cos2, sin2 = p * p - q * q, 2 * p * q
    c = np.zeros((frame_from.shape[0], 4, 4))
    c[:, 0, 0] = c[:, 3, 3] = 1.0
    c[:, 1, 1] = c[:, 2, 2] = cos2
    c[:, 1, 2], c[:, 2, 1] = -sin2, sin2
    return c


def reexpress_mueller(
    mueller: np.ndarray,
    in_from: np.ndarray,
    in_to: np.ndarray,
    out_from: np.ndarray,
    out_to: np.ndarray,
) -> np.ndarray:
    """M' = C_o M C_iᵀ: the same Mueller matrices between another pair of frames.

    C_i (C_o) is the Stokes rotation from ``in_from`` to ``in_to`` (``out_from`` to
    ``out_to``), frames sharing z: the matrix of :func:`nesp_s2l2.frames.rotate_stokes` (the
    rotator rule of docs/conventions.md; Mitsuba's ``rotate_mueller_basis``). Frames are
    not validated here (:func:`bsdf_mueller` checks user frames).

    Args:
        mueller: ``(N, 4, 4)`` from Stokes in ``in_from`` to Stokes in ``out_from``.
        in_from, in_to, out_from, out_to: ``(N, 3, 3)`` frames.

    Returns:
        ``(N, 4, 4)`` float64 from Stokes in ``in_to`` to Stokes in ``out_to``.
    """
    c_in = _stokes_rotation(in_from, in_to)
    c_out = _stokes_rotation(out_from, out_to)
    return c_out @ np.asarray(mueller, dtype=np.float64) @ np.swapaxes(c_in, -1, -2)


def _resolve_frames(name: str, frame: FrameArg, z: np.ndarray, what: str) -> np.ndarray:
    """User frames (array, or callable z → frames) checked to have z = ``z``."""
    if callable(frame):
        frame = frame(z)
    arr = np.asarray(frame, dtype=np.float64)
    n = z.shape[0]
    if arr.shape != (n, 3, 3):
        raise ValueError(f"{name}: expected shape ({n}, 3, 3), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: contains non-finite values")
    gram = np.abs(np.swapaxes(arr, -1, -2) @ arr - np.eye(3)).reshape(n, 9).max(axis=1)
    bad = (gram > _Z_TOL) | (np.linalg.det(arr) <= 0)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"{name}: frames must be orthonormal and right-handed (row {k})")
    dz = np.abs(arr[:, :, 2] - z).max(axis=1) if n else np.zeros(0)
    if n and float(dz.max()) > _Z_TOL:
        k = int(dz.argmax())
        raise ValueError(
            f"{name}: column z must be {what} (the direction of travel); row {k} has "
            f"z = {arr[k, :, 2].tolist()}, expected {z[k].tolist()}"
        )
    return arr


def _check_wavelength(wavelength: float) -> float:
    wl = float(wavelength)
    if not np.isfinite(wl) or not 360.0 <= wl <= 830.0:
        raise ValueError(f"wavelength: expected nm within Mitsuba's [360, 830], got {wl:g}")
    return wl


def _interaction(mi: Any, wavelength: float) -> Any:
    si = mi.SurfaceInteraction3f()
    si.n = mi.Normal3f(0.0, 0.0, 1.0)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))  # identity: local = world
    si.wavelengths = mi.UnpolarizedSpectrum(wavelength, wavelength, wavelength, wavelength)
    return si


def _finish(
    m_mi: np.ndarray,
    wi: np.ndarray,
    wo: np.ndarray,
    frame_in: FrameArg,
    frame_out: FrameArg,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Re-express matrices from Mitsuba's bases into the requested frames."""
    f_in_mi, f_out_mi = mitsuba_frames(wi, wo)
    f_in = f_in_mi if frame_in is None else _resolve_frames("frame_in", frame_in, -wi, "−wi")
    f_out = f_out_mi if frame_out is None else _resolve_frames("frame_out", frame_out, wo, "wo")
    if frame_in is None and frame_out is None:
        return m_mi, f_in, f_out
    return reexpress_mueller(m_mi, f_in_mi, f_in, f_out_mi, f_out), f_in, f_out


def bsdf_mueller(
    bsdf: dict[str, Any] | Any,
    wi: np.ndarray,
    wo: np.ndarray,
    frame_in: FrameArg = None,
    frame_out: FrameArg = None,
    wavelength: float = 550.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mueller matrices of ``BSDF.eval`` (radiance mode) at direction pairs.

    Args:
        bsdf: a Mitsuba plugin dict or a loaded ``mi.BSDF`` (non-delta lobes only; delta
            lobes give 0 here, see :func:`delta_bsdf_mueller`).
        wi: ``(N, 3)`` unit light directions, local frame (from the surface to the light).
        wo: ``(N, 3)`` unit outgoing directions, local frame. Pairs below the surface are
            accepted; Mitsuba returns 0 there for one-sided BSDFs.
        frame_in: ``None`` (Mitsuba's basis ``duff_frame(−wi)``), ``(N, 3, 3)`` frames with
            z = −wi, or a callable mapping ``(N, 3)`` directions of travel to such frames
            (e.g. :func:`nesp_s2l2.frames.theta_phi_frame`).
        frame_out: likewise, z = wo (``None``: ``duff_frame(wo)``).
        wavelength: nm; all four spectral channels are set to it and channel 0 is read.

    Returns:
        (M, frame_in, frame_out): ``(N, 4, 4)``, ``(N, 3, 3)``, ``(N, 3, 3)`` float64.
        M = f(wi, wo) |cos θ_wi| exactly as ``eval`` returns it (cosine included), from
        Stokes in ``frame_in`` to Stokes in ``frame_out``.
    """
    wi = _check_directions("wi", wi)
    wo = _check_directions("wo", wo, wi.shape[0])
    wl = _check_wavelength(wavelength)
    mi = _mitsuba()
    b = load_bsdf(bsdf)
    si = _interaction(mi, wl)
    ctx = mi.BSDFContext()
    vec = mi.Vector3f
    out = np.empty((wi.shape[0], 4, 4), dtype=np.float64)
    for k, (a, c) in enumerate(zip(wi.tolist(), wo.tolist(), strict=True)):
        si.wi = vec(c)  # Mitsuba's si.wi: towards the viewer (our wo)
        # np.array of a spectral Mueller matrix: (row, column, channel).
        out[k] = np.array(b.eval(ctx, si, vec(a)))[:, :, 0]
    return _finish(out, wi, wo, frame_in, frame_out)


#: The Mitsuba BSDFs of the Mueller studies (docs/mueller.md): GGX lobes of α 0.3.
STUDY_BSDFS: dict[str, dict[str, Any]] = {
    "pplastic": {"type": "pplastic", "alpha": 0.3},
    "roughconductor": {"type": "roughconductor", "material": "Au", "alpha": 0.3},
}


def mueller_function(
    bsdf: dict[str, Any] | Any, wavelength: float = 550.0
) -> Callable[[Any, Any, Any, Any], np.ndarray]:
    """``fn(wi, wo, frame_in, frame_out) -> M (N, 4, 4)``: :func:`bsdf_mueller` of one loaded
    BSDF in given frames, matrices only — the evaluator signature of
    :data:`nesp_s2l2.mueller_table.MuellerFunction` (numpy or torch in, float64 numpy out).

    For the interpolation study and the tables: ~2 s per 10⁵ pairs on the scalar variant (one
    eval call a pair; see the module docstring).
    """
    loaded = load_bsdf(bsdf)
    _check_wavelength(wavelength)

    def fn(wi: Any, wo: Any, frame_in: Any, frame_out: Any) -> np.ndarray:
        arrays = [np.asarray(a, dtype=np.float64) for a in (wi, wo, frame_in, frame_out)]
        return bsdf_mueller(loaded, *arrays, wavelength=wavelength)[0]

    return fn


_LOBE_FLAGS = {"reflection": "DeltaReflection", "transmission": "DeltaTransmission", "null": "Null"}


def _pick_lobe(mi: Any, b: Any, lobe: Lobe | None) -> Lobe:
    flags = int(b.flags())
    present = [
        name for name, flag in _LOBE_FLAGS.items() if flags & int(getattr(mi.BSDFFlags, flag))
    ]
    if lobe is None:
        if len(present) != 1:
            raise ValueError(
                f"lobe: this BSDF has the delta lobes {present or 'none'}; pass lobe= one of "
                f"{list(_LOBE_FLAGS)} (a BSDF with one delta lobe needs none)"
            )
        return present[0]  # type: ignore[return-value]
    if lobe not in _LOBE_FLAGS:
        raise ValueError(f"lobe: expected one of {list(_LOBE_FLAGS)}, got {lobe!r}")
    if lobe not in present:
        raise ValueError(f"lobe: {lobe!r} is not a delta lobe of this BSDF (it has {present})")
    return lobe


def delta_bsdf_mueller(
    bsdf: dict[str, Any] | Any,
    wi: np.ndarray,
    frame_in: FrameArg = None,
    frame_out: FrameArg = None,
    wavelength: float = 550.0,
    lobe: Lobe | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mueller matrices of a delta BSDF from ``BSDF.sample`` (its deterministic direction).

    Only the chosen lobe is enabled (``ctx.type_mask``), so the pdf is 1 and the sample
    weight is the Mueller matrix itself: Mitsuba's ``specular_reflection`` /
    ``specular_transmission`` (dielectric transmission times (n_t/n_i)², radiance mode) or the
    polarizer / retarder element. The outgoing direction is found by a first
    importance-mode sample at ``si.wi = wi``; the matrix is then the RADIANCE-mode sample at
    ``si.wi = wo`` (whose sampled direction is checked to be ``wi`` again), as a path tracer
    sees it.

    Args:
        bsdf: plugin dict or ``mi.BSDF`` with delta lobes.
        wi: ``(N, 3)`` unit light directions in the local frame.
        frame_in: ``None`` (``duff_frame(−wi)``), ``(N, 3, 3)`` frames with z = −wi, or a
            callable z → frames.
        frame_out: ``None`` (``duff_frame(wo)``) or a callable z → frames (the array form
            needs ``wo`` in advance: z within 1e-6 of the returned ``wo``).
        wavelength: nm, as in :func:`bsdf_mueller`.
        lobe: ``"reflection"``, ``"transmission"`` or ``"null"`` (polarizer, retarder);
            needed only when the BSDF has more than one delta lobe (``dielectric``).

    Returns:
        (M, frame_in, frame_out, wo): ``(N, 4, 4)``, ``(N, 3, 3)``, ``(N, 3, 3)``, ``(N, 3)``
        float64. ``wo`` is exact for reflection ((−x, −y, z)) and null (−wi) lobes and
        Mitsuba's float32 refraction, renormalized, for transmission. Where the lobe does not
        apply (e.g. a conductor lit from below, total internal reflection for transmission)
        M is 0 and wo is the mirror direction.
    """
    wi = _check_directions("wi", wi)
    wl = _check_wavelength(wavelength)
    mi = _mitsuba()
    b = load_bsdf(bsdf)
    chosen = _pick_lobe(mi, b, lobe)
    si = _interaction(mi, wl)
    ctx = mi.BSDFContext(mi.TransportMode.Radiance)
    ctx.type_mask = int(getattr(mi.BSDFFlags, _LOBE_FLAGS[chosen]))
    ctx_imp = mi.BSDFContext(mi.TransportMode.Importance)
    ctx_imp.type_mask = ctx.type_mask
    vec, pt = mi.Vector3f, mi.Point2f(0.5, 0.5)
    n = wi.shape[0]
    out = np.zeros((n, 4, 4), dtype=np.float64)
    wo = np.empty_like(wi)
    wo[:, :2], wo[:, 2] = -wi[:, :2], wi[:, 2]  # mirror (reflection, and the fallback)
    if chosen == "null":
        wo = -wi
    for k, a in enumerate(wi.tolist()):
        if chosen == "transmission":
            si.wi = vec(a)
            bs, weight = b.sample(ctx_imp, si, 0.5, pt)
            if float(bs.pdf) <= 0.0 or not np.array(weight).any():
                continue  # total internal reflection, or no such lobe on this side
            w = np.array(bs.wo, dtype=np.float64)
            wo[k] = w / np.linalg.norm(w)
        si.wi = vec(wo[k].tolist())
        bs, weight = b.sample(ctx, si, 0.5, pt)
        if float(bs.pdf) <= 0.0:
            continue
        back = np.array(bs.wo, dtype=np.float64)
        if np.abs(back - np.asarray(a)).max() > 1e-4:
            raise RuntimeError(
                f"wi: Mitsuba's radiance-mode sample at row {k} went to {back.tolist()}, "
                f"not back to wi = {a} (not a deterministic delta lobe?)"
            )
        out[k] = np.array(weight)[:, :, 0]
    m, f_in, f_out = _finish(out, wi, wo, frame_in, frame_out)
    return m, f_in, f_out, wo
