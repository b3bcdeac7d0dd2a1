"""A real capture's polarizer angle sense from a physical cue, without training: the
plane-of-incidence tilt of light reflected by horizontal surfaces (a table top, a book top).

Physics. Light reflected by a surface of normal n is polarized perpendicular to the plane of
incidence (specular reflection, Fresnel) or parallel to it (diffuse reflection, refraction out
of the surface). The plane of incidence contains the camera ray d and n; its perpendicular is
``s = n × d``, so it depends on the pixel's ray only, not on the depth where the ray meets the
surface. For a horizontal surface n is the world up. Seen by a camera, s has the image angle

    ψ = atan2(s · y, s · x)

in a frame (x, y) of the pixel (below). Specular reflection has AoLP φ = ψ, diffuse
reflection φ = ψ + 90°; in both cases 4φ = 4ψ modulo 360°, so sin 4φ = sin 4ψ: the quadrupled
angle is blind to the specular / diffuse ambiguity (4 (ψ + 90°) = 4ψ + 360°) and so is
everything here. ψ is near 0 at the image centre (the plane of incidence of a level camera's
central ray is vertical, s horizontal) and tilts with opposite signs left and right of it: the
plane-of-incidence lines converge at the image of the nadir, far below a camera looking
slightly down. A polarizer angle read in the wrong sense mirrors the measured AoLP, φ → −φ
(s2 → −s2), which turns sin 4φ into −sin 4φ: its tilt then anti-correlates with ψ's.

The statistic (:func:`view_sums`, :func:`statistic`, :func:`summary`), over the pixels of a
region (the table, :func:`region_mask`) whose DoLP = √(s1² + s2²) / s0 is at least
``dolp_min``: with a = sin 4φ, b = sin 4ψ and weights w = DoLP,

- ``r``: the w-weighted correlation of a and b WITHIN the views, pooled: a and b centred on
  their weighted means in each view, r = Σ_v C_v / √(Σ_v A_v · Σ_v B_v) with C_v = Σ w (a − ā_v)
  (b − b̄_v), A_v, B_v the same of a², b² (one view: its Pearson correlation). It is the cue
  itself, the tilt across each image, and blind to anything constant over a view: a polarizer
  mounted a little turned, the camera's roll, and the offset of ψ a slightly wrong world up
  gives. The other sense reads −a, so r(down) = −r(up) exactly: the sign of r(up) is the
  answer, its size how clearly. ``r_total`` (all pixels pooled, centred once) and
  ``r_between`` (the views' mean a against their mean b, weighted by Σ w) split it: the
  between-view part leans on the world up and on whatever sets each view's mean AoLP;
- ``agree``: the fraction of pixels whose tilt signs agree, sign(a − ā_v) = sign(b − b̄_v)
  (the other sense: the fraction where they differ); ``agree_raw``: sign a = sign b, uncentred;
- ``alignment``: the w-weighted mean of cos 4(φ − ψ), 1 when every AoLP is ψ or ψ + 90°, in
  each sense (φ → −φ for ``down``); alignment(up) − alignment(down) = 2 Σ w a b / Σ w;
- how much there is to see: ``psi_spread_deg`` = √(Σ B_v / Σ w) / 4 (about the within-view
  RMS spread of ψ, degrees) and ``phi_spread_deg`` the same of φ (noise included): were the
  AoLP ψ plus independent noise, r would be about their ratio; ``slope`` = Σ C_v / Σ B_v, the
  within-view regression slope of a on b (1 when the AoLP tilts exactly as ψ; −1 in the other
  sense);
- its spread: r per view, a sign test over the views, and a bootstrap over views (views are
  resampled with their pixels: neighbouring pixels are not independent, views nearly are). The
  data decide a sense when the bootstrap's 95 % interval of the pooled r excludes 0.

Frames. Cameras are OpenGL camera-to-world matrices (x right, y up, z back; the camera looks
along −z), as :class:`~nesp_s2l2.data.types.View` holds them; rays come from
:func:`nesp_s2l2.data.rays.pixel_rays`. Stokes parameters are the reader's with
``angle_sense="up"``: φ = ½ atan2(s2, s1) counts from image right towards image up
(docs/conventions.md). ψ is measured in one of two frames (``frame``):

- ``"ray"`` (default): the pixel's Mitsuba camera frame (x = normalize(d × up_cam), y = z × x,
  z = −d, up_cam the camera's y axis), the frame :class:`~nesp_s2l2.data.types.View` says its
  Stokes images are in. Its x and y are perpendicular to d, as the E-fields of both
  reflections are, so the diffuse AoLP is exactly ψ + 90° there;
- ``"image"``: the camera's own x (right) and y (up) axes, i.e. s projected onto the sensor
  plane, the angle a flat polarizer would read if it passed the E-field's projection onto its
  plane. Projection does not keep right angles off the axis, so the two reflections are
  90° apart only near the image centre. The frames differ by about x_n · y_n radians at
  normalized image coordinates (x_n, y_n) (under 1° in an 18° field of view): a check that the
  answer does not lean on that second-order difference.

World up (:func:`world_up`): ``"centres"`` (default) is the normal of the least-squares plane
through the camera centres (nerfstudio's ``pca`` orientation), oriented along the cameras' mean
up; right for cameras on horizontal rings, even rings covering half a turn. ``"mean"`` is the
cameras' mean up vector (:func:`nesp_s2l2.capture.world.mean_up`), right for level cameras all
around the scene, tilted towards the scene's far side by cameras that look down from one side.

``scripts/angle_sense.py`` is the command line (:func:`capture_angle_sense` on a folder).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from nesp_s2l2.capture.world import mean_up
from nesp_s2l2.data import load_dataset
from nesp_s2l2.data.rays import intrinsics_vector, pixel_rays
from nesp_s2l2.data.types import Intrinsics, View

__all__ = [
    "SENSES",
    "REGIONS",
    "FRAMES",
    "UPS",
    "PRIMARY",
    "incidence_angle",
    "region_mask",
    "world_up",
    "view_sums",
    "statistic",
    "summary",
    "capture_angle_sense",
]

SENSES = ("up", "down")
#: Region rules (:func:`region_mask`), every one without the object mask and above-horizon rays;
#: ``top_quarter`` is a control (wall, objects: little horizontal surface, so r ≈ 0 expected).
REGIONS = ("below", "bottom_quarter", "bottom_half", "outside", "top_quarter")
PROFILE_BINS = 8  # image-column bins of the tilt profile
FRAMES = ("ray", "image")
UPS = ("centres", "mean")
#: The configuration stated before looking at the answer; the others vary one factor each.
PRIMARY: dict[str, Any] = {"region": "below", "up": "centres", "frame": "ray", "dolp_min": 0.02}
ALTERNATIVES: dict[str, tuple[Any, ...]] = {
    "region": REGIONS,
    "up": UPS,
    "frame": FRAMES,
    "dolp_min": (0.01, 0.02, 0.05),
}
S0_MIN = 1e-3  # darker pixels (linear s0, the reader's [0, 1] scale) have no usable AoLP


# ----------------------------------------------------------------------------- geometry
def incidence_angle(
    c2w: torch.Tensor | np.ndarray,
    intrinsics: Intrinsics,
    width: int,
    height: int,
    up: Sequence[float] | np.ndarray,
    frame: str = "ray",
) -> tuple[np.ndarray, np.ndarray]:
    """ψ per pixel: the image angle (from x towards y, radians in (−π, π]) of s = n × d, the
    perpendicular of the plane of incidence on a surface of normal n = ``up`` (module
    docstring), in ``frame`` ``"ray"`` (each pixel's Mitsuba camera frame) or ``"image"`` (the
    camera's x right, y up: s projected onto the sensor plane); and the ``(H, W)`` bool of the
    pixels where it is defined and a horizontal surface below the camera can be seen: the ray
    points down (d · n < 0).

    ``c2w``: ``(4, 4)`` OpenGL camera-to-world; ``intrinsics`` of the ``width × height``
    image; rays from :func:`~nesp_s2l2.data.rays.pixel_rays` (pixel centres at +0.5)."""
    if frame not in FRAMES:
        raise ValueError(f"frame: expected one of {FRAMES}, got {frame!r}")
    c2w = torch.as_tensor(np.asarray(c2w, np.float64))
    n = torch.as_tensor(np.asarray(up, np.float64))
    n = n / torch.linalg.vector_norm(n)
    rows, cols = torch.meshgrid(
        torch.arange(height, dtype=torch.float64),
        torch.arange(width, dtype=torch.float64),
        indexing="ij",
    )
    _, d, frames = pixel_rays(
        c2w, intrinsics_vector(intrinsics), rows.reshape(-1), cols.reshape(-1), frame == "ray"
    )
    s = torch.linalg.cross(n.expand_as(d), d, dim=-1)
    if frame == "image":
        x, y = c2w[:3, 0].expand_as(d), c2w[:3, 1].expand_as(d)
    else:
        assert frames is not None
        x, y = frames[..., 0], frames[..., 1]
    sx, sy = (s * x).sum(-1), (s * y).sum(-1)
    psi = torch.atan2(sy, sx)
    valid = (torch.hypot(sx, sy) > 1e-9) & ((d * n).sum(-1) < 0)
    return psi.reshape(height, width).numpy(), valid.reshape(height, width).numpy()


def region_mask(object_mask: np.ndarray | torch.Tensor | None, rule: str, height: int, width: int):
    """``(H, W)`` bool: the pixels of region ``rule``, never on the object (the bottle):

    - ``below``: the rows strictly below the object's lowest row (the bottle stands on the
      table, so what lies in front of its foot is table or book); none without an object;
    - ``bottom_quarter`` / ``bottom_half``: the image's lowest quarter / half of the rows;
    - ``outside``: every pixel off the object (the wall and the other objects too: not a table
      region, the table diluted);
    - ``top_quarter``: the image's highest quarter of the rows, a control (wall, other
      objects, little horizontal surface): no correlation is expected there."""
    if rule not in REGIONS:
        raise ValueError(f"region: expected one of {REGIONS}, got {rule!r}")
    obj = (
        np.zeros((height, width), bool)
        if object_mask is None
        else np.asarray(torch.as_tensor(object_mask).numpy(), bool)
    )
    if obj.shape != (height, width):
        raise ValueError(f"object_mask: expected {(height, width)}, got {obj.shape}")
    rows = np.arange(height)[:, None]
    if rule == "below":
        hit = np.flatnonzero(obj.any(1))
        keep = rows > hit[-1] if hit.size else np.zeros((height, 1), bool)
    elif rule == "bottom_quarter":
        keep = rows >= height - height // 4
    elif rule == "bottom_half":
        keep = rows >= height - height // 2
    elif rule == "top_quarter":
        keep = rows < height // 4
    else:
        keep = np.ones((height, 1), bool)
    return np.broadcast_to(keep, (height, width)) & ~obj


def world_up(c2ws: np.ndarray, method: str = "centres") -> np.ndarray:
    """``(3,)`` unit world up of ``(N, 4, 4)`` OpenGL camera-to-world matrices: ``centres`` —
    the normal of the least-squares plane through the camera centres (its smallest principal
    axis; at least 3 centres not on one line), oriented along :func:`mean_up`; ``mean`` —
    :func:`mean_up`."""
    c2ws = np.asarray(c2ws, np.float64)
    mean = mean_up(c2ws)
    if method == "mean":
        return mean
    if method != "centres":
        raise ValueError(f"up: expected one of {UPS}, got {method!r}")
    centres = c2ws[:, :3, 3] - c2ws[:, :3, 3].mean(0)
    if len(centres) < 3:
        raise ValueError(f"up 'centres': needs 3 or more cameras, got {len(centres)}")
    _, sv, vt = np.linalg.svd(centres, full_matrices=False)
    if sv[1] <= 1e-9 * max(sv[0], 1e-300):
        raise ValueError("up 'centres': the camera centres lie on one line (no plane)")
    normal = vt[-1]
    return normal * (1.0 if normal @ mean >= 0 else -1.0)


# ----------------------------------------------------------------------------- the statistic
def view_sums(
    stokes: np.ndarray | torch.Tensor,
    c2w: np.ndarray | torch.Tensor,
    intrinsics: Intrinsics,
    up: Sequence[float] | np.ndarray,
    region: np.ndarray | torch.Tensor,
    *,
    dolp_min: float = PRIMARY["dolp_min"],
    frame: str = PRIMARY["frame"],
    observed: np.ndarray | torch.Tensor | None = None,
) -> dict[str, float]:
    """The sums one view adds to the statistic (:func:`statistic` turns them into it).

    Args:
        stokes: ``(H, W, 3)`` measured s0, s1, s2 (one colour, or the mean of the colours) in
            our convention read with ``angle_sense="up"`` (module docstring), or ``(H, W, 4)``
            (s3 ignored).
        c2w, intrinsics: the view's OpenGL camera-to-world and intrinsics.
        up: the horizontal surfaces' normal (world up).
        region: ``(H, W)`` bool, the pixels that may count (:func:`region_mask`).
        dolp_min: pixels count where DoLP ≥ this (and s0 > :data:`S0_MIN`).
        frame: ψ's frame (:func:`incidence_angle`).
        observed: ``(H, W)`` bool, False where a component is unobserved (saturated); None: all.

    Returns, with a = sin 4φ, b = sin 4ψ, w = DoLP over the pixels that count: ``n`` (their
    number), ``w`` = Σ w, ``wa`` = Σ w a, ``wb``, ``waa``, ``wbb``, ``wab``; ``caa``, ``cbb``,
    ``cab`` the same centred on this view's weighted means; ``wcc`` = Σ w cos 4φ cos 4ψ;
    ``agree`` / ``disagree`` (pixels whose centred a and b have equal / opposite signs),
    ``agree_raw`` / ``disagree_raw`` (uncentred); ``region`` (pixels of the region where ψ is
    defined), ``psi_sq`` = Σ w ψ₄² (ψ₄ = ψ folded to (−45°, 45°], radians²); ``col_w``,
    ``col_a``, ``col_b``: lists of Σ w, Σ w (a − ā_v), Σ w (b − b̄_v) over
    :data:`PROFILE_BINS` bins of image columns, left to right (the tilt profile).
    """
    s = np.asarray(torch.as_tensor(stokes).double().numpy())
    if s.ndim != 3 or s.shape[2] not in (3, 4):
        raise ValueError(f"stokes: expected (H, W, 3) or (H, W, 4), got {s.shape}")
    height, width = s.shape[:2]
    psi, valid = incidence_angle(c2w, intrinsics, width, height, up, frame)
    keep = np.asarray(torch.as_tensor(region).numpy(), bool) & valid
    if observed is not None:
        keep &= np.asarray(torch.as_tensor(observed).numpy(), bool)
    s0, s1, s2 = s[..., 0], s[..., 1], s[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        dolp = np.hypot(s1, s2) / s0
    finite = np.isfinite(s0) & np.isfinite(s1) & np.isfinite(s2)
    region_count = int(keep.sum())
    keep &= finite & (s0 > S0_MIN) & (dolp >= dolp_min)
    phi = 0.5 * np.arctan2(s2[keep], s1[keep])
    w = dolp[keep]
    p = psi[keep]
    a, b = np.sin(4 * phi), np.sin(4 * p)
    total = float(w.sum())
    ca = a - (w * a).sum() / total if total > 0 else a
    cb = b - (w * b).sum() / total if total > 0 else b
    sign, sign_raw = np.sign(ca) * np.sign(cb), np.sign(a) * np.sign(b)
    tilt = 0.25 * np.angle(np.exp(4j * p))  # ψ modulo 90°, in (−45°, 45°]
    column = np.broadcast_to(np.arange(width) * PROFILE_BINS // width, (height, width))[keep]
    profile = {
        "col_w": np.bincount(column, w, PROFILE_BINS).tolist(),
        "col_a": np.bincount(column, w * ca, PROFILE_BINS).tolist(),
        "col_b": np.bincount(column, w * cb, PROFILE_BINS).tolist(),
    }
    return {
        "n": float(keep.sum()),
        "w": total,
        "wa": float((w * a).sum()),
        "wb": float((w * b).sum()),
        "waa": float((w * a * a).sum()),
        "wbb": float((w * b * b).sum()),
        "wab": float((w * a * b).sum()),
        "caa": float((w * ca * ca).sum()),
        "cbb": float((w * cb * cb).sum()),
        "cab": float((w * ca * cb).sum()),
        "wcc": float((w * np.cos(4 * phi) * np.cos(4 * p)).sum()),
        "agree": float((sign > 0).sum()),
        "disagree": float((sign < 0).sum()),
        "agree_raw": float((sign_raw > 0).sum()),
        "disagree_raw": float((sign_raw < 0).sum()),
        "region": float(region_count),
        "psi_sq": float((w * tilt * tilt).sum()),
        **profile,
    }


def _stats_arrays(sums: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Sense ``up``'s r (within views), r_total, agree, agree_raw, alignment (up, down) of
    sums (arrays of any batch shape: one view, several added, bootstrap resamples)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        w = sums["w"]
        ma, mb = sums["wa"] / w, sums["wb"] / w
        cov = sums["wab"] / w - ma * mb
        va = np.maximum(sums["waa"] / w - ma * ma, 0.0)
        vb = np.maximum(sums["wbb"] / w - mb * mb, 0.0)
        return {
            "r": sums["cab"] / np.sqrt(sums["caa"] * sums["cbb"]),
            "r_total": cov / np.sqrt(va * vb),
            "slope": sums["cab"] / sums["cbb"],
            "agree": sums["agree"] / (sums["agree"] + sums["disagree"]),
            "agree_raw": sums["agree_raw"] / (sums["agree_raw"] + sums["disagree_raw"]),
            "alignment_up": (sums["wcc"] + sums["wab"]) / w,
            "alignment_down": (sums["wcc"] - sums["wab"]) / w,
        }


def _between(table: dict[str, np.ndarray]) -> float:
    """Sense ``up``'s Σ w-weighted correlation over views of the views' mean a and mean b."""
    w = table["w"]
    used = w > 0
    if used.sum() < 2:
        return math.nan
    w = w[used]
    ma, mb = table["wa"][used] / w, table["wb"][used] / w
    da, db = ma - (w * ma).sum() / w.sum(), mb - (w * mb).sum() / w.sum()
    den = math.sqrt(float((w * da * da).sum() * (w * db * db).sum()))
    return float((w * da * db).sum()) / den if den > 0 else math.nan


def statistic(sums: dict[str, float], between: float = math.nan) -> dict[str, Any]:
    """The statistic of ``sums`` (one view's :func:`view_sums`, or several views' added), for
    both senses: ``{"up": {...}, "down": {...}}`` with ``r`` (the within-view weighted
    correlation of sin 4φ and sin 4ψ), ``r_total``, ``r_between`` (``between``, sense up, from
    :func:`summary`), ``slope``, ``agree``, ``agree_raw``, ``alignment`` (module docstring); plus
    ``pixels``, ``region_pixels``, ``psi_rms_deg`` (the DoLP-weighted RMS of ψ modulo 90°,
    offsets included), ``psi_spread_deg`` and ``phi_spread_deg``. NaN where undefined (no
    pixels, or no spread of a or b)."""
    arr = {k: np.asarray(v, np.float64) for k, v in sums.items()}
    st = {k: float(v) for k, v in _stats_arrays(arr).items()}
    w = float(sums["w"])

    def spread(key: str) -> float:
        return math.degrees(0.25 * math.sqrt(sums[key] / w)) if w > 0 else math.nan

    up = {
        "r": st["r"],
        "r_total": st["r_total"],
        "r_between": between,
        "slope": st["slope"],
        "agree": st["agree"],
        "agree_raw": st["agree_raw"],
        "alignment": st["alignment_up"],
    }
    down = {
        "r": -st["r"],
        "r_total": -st["r_total"],
        "r_between": -between,
        "slope": -st["slope"],
        "agree": 1.0 - st["agree"],
        "agree_raw": 1.0 - st["agree_raw"],
        "alignment": st["alignment_down"],
    }
    return {
        "pixels": int(sums["n"]),
        "region_pixels": int(sums["region"]),
        "psi_rms_deg": math.degrees(math.sqrt(sums["psi_sq"] / w)) if w > 0 else math.nan,
        "psi_spread_deg": spread("cbb"),
        "phi_spread_deg": spread("caa"),
        "up": up,
        "down": down,
    }


def _profile(per_view: Sequence[dict[str, Any]]) -> dict[str, list[float]] | None:
    """The pooled tilt profile over image columns (left to right): per bin the DoLP-weighted
    mean of the within-view centred sin 4φ and sin 4ψ, as angles (degrees, arcsin(·) / 4;
    sense ``up``; the other sense negates ``phi_deg``); None without the per-column sums."""
    if not per_view or "col_w" not in per_view[0]:
        return None
    w, a, b = (np.sum([s[k] for s in per_view], axis=0) for k in ("col_w", "col_a", "col_b"))
    with np.errstate(divide="ignore", invalid="ignore"):
        deg = [np.degrees(np.arcsin(np.clip(x / w, -1, 1)) / 4) for x in (a, b)]
    return {
        "pixels_weight": w.tolist(),
        "phi_deg": deg[0].tolist(),
        "psi_deg": deg[1].tolist(),
    }


def _sign_test(positive: int, negative: int) -> float:
    """Two-sided exact binomial p-value of ``positive`` of ``positive + negative`` at ½."""
    n = positive + negative
    if n == 0:
        return math.nan
    k = min(positive, negative)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def summary(
    per_view: Sequence[dict[str, float]],
    names: Sequence[str] | None = None,
    *,
    bootstrap: int = 2000,
    seed: int = 0,
    level: float = 0.95,
    block: int = 10,
) -> dict[str, Any]:
    """Pooled statistic of several views' :func:`view_sums` (in capture order), with its
    spread: per-view r (its median, quartiles, how many views are positive / negative and a
    two-sided sign test), two bootstraps (``bootstrap`` resamples each, seeded: the ``level``
    intervals of the pooled r and agreement, sense ``up``): over views, and over circular
    moving blocks of ``block`` consecutive views (neighbours on a ring are alike); and the
    ``decision``: ``up`` / ``down`` when both intervals of r exclude 0 on that side, else
    ``undecided`` (so too with fewer than 2 views that have pixels). Views without pixels add
    nothing (their r is NaN)."""
    names = list(names) if names is not None else [str(i) for i in range(len(per_view))]
    if len(names) != len(per_view):
        raise ValueError(f"names: {len(names)} for {len(per_view)} views")
    used = sum(1 for s in per_view if s["n"] > 0)
    out: dict[str, Any] = {"views": len(per_view), "views_used": used}
    if not used:
        out.update({"pooled": None, "decision": "undecided", "per_view": []})
        return out
    scalar = [k for k in per_view[0] if not k.startswith("col_")]
    table = {k: np.array([s[k] for s in per_view], np.float64) for k in scalar}
    out["pooled"] = statistic({k: float(v.sum()) for k, v in table.items()}, _between(table))
    out["pooled"]["column_profile"] = _profile(per_view)
    each = _stats_arrays(table)
    r_view = each["r"]
    finite = r_view[np.isfinite(r_view)]
    pos, neg = int((finite > 0).sum()), int((finite < 0).sum())
    out["per_view_r"] = {
        "median": float(np.median(finite)) if finite.size else math.nan,
        "q25": float(np.quantile(finite, 0.25)) if finite.size else math.nan,
        "q75": float(np.quantile(finite, 0.75)) if finite.size else math.nan,
        "positive": pos,
        "negative": neg,
        "sign_test_p": _sign_test(pos, neg),
    }
    lo_q, hi_q = (1 - level) / 2, 1 - (1 - level) / 2
    rng = np.random.default_rng(seed)
    count = len(per_view)
    intervals = {}
    for name, length in (("views", 1), ("blocks", max(1, min(int(block), count)))):
        # moving blocks of `length` consecutive views (circular): views next to each other on
        # a ring see the table alike, so single-view resampling may be too confident
        starts = rng.integers(0, count, size=(int(bootstrap), -(-count // length)))
        idx = ((starts[:, :, None] + np.arange(length)) % count).reshape(int(bootstrap), -1)
        boot = _stats_arrays({k: v[idx[:, :count]].sum(1) for k, v in table.items()})
        r_b, g_b = boot["r"][np.isfinite(boot["r"])], boot["agree"][np.isfinite(boot["agree"])]
        intervals[name] = (
            [float(np.quantile(r_b, lo_q)), float(np.quantile(r_b, hi_q))],
            [float(np.quantile(g_b, lo_q)), float(np.quantile(g_b, hi_q))],
        )
    out["bootstrap"] = {
        "resamples": int(bootstrap),
        "level": level,
        "block": max(1, min(int(block), count)),
        "r_up": intervals["views"][0],
        "agree_up": intervals["views"][1],
        "r_up_blocks": intervals["blocks"][0],
        "agree_up_blocks": intervals["blocks"][1],
    }
    lows = [intervals[k][0][0] for k in intervals]
    highs = [intervals[k][0][1] for k in intervals]
    decided = used >= 2  # one view has no spread to resample
    out["decision"] = (
        "up" if decided and min(lows) > 0 else "down" if decided and max(highs) < 0 else "undecided"
    )
    out["per_view"] = [
        {
            "view": n,
            "pixels": int(s["n"]),
            "r_up": float(r),
            "agree_up": float(g),
        }
        for n, s, r, g in zip(names, per_view, r_view, each["agree"], strict=True)
    ]
    return out


# ----------------------------------------------------------------------------- a capture
def _grey_stokes(view: View) -> tuple[np.ndarray, np.ndarray]:
    """(``(H, W, 3)`` s0, s1, s2 averaged over the colours, ``(H, W)`` observed: every colour's
    s0, s1, s2) of a view read with its images."""
    if view.stokes is None:
        raise ValueError(f"view {view.name!r}: no Stokes image")
    s = view.stokes[..., :3].double().numpy()
    if view.mask is None:
        observed = np.ones(s.shape[:2], bool)
    else:
        observed = view.mask[..., :3].numpy().all(axis=(2, 3))
    return s.mean(axis=2), observed


def _configs(primary: dict[str, Any], alternatives: dict[str, Sequence[Any]]):
    """The primary configuration, then each alternative value of one factor at a time."""
    out = [dict(primary)]
    for key, values in alternatives.items():
        out += [{**primary, key: v} for v in values if v != primary[key]]
    return out


def capture_angle_sense(
    root: str | os.PathLike,
    *,
    format: str = "angles",
    downscale: int = 2,
    response: str = "srgb",
    primary: dict[str, Any] | None = None,
    alternatives: dict[str, Sequence[Any]] | None = None,
    bootstrap: int = 2000,
    seed: int = 0,
    block: int = 10,
) -> dict[str, Any]:
    """The angle-sense statistic of the capture folder ``root`` read by the project's reader
    (:func:`nesp_s2l2.data.load_dataset` in ``format``, with ``angle_sense="up"``,
    ``downscale``, ``response``, every view of every split, colours averaged), for the
    ``primary`` configuration (:data:`PRIMARY`: region rule, world-up method, ψ's frame,
    DoLP threshold) and each one-factor-at-a-time change of it (``alternatives``, default
    :data:`ALTERNATIVES`); ``bootstrap``, ``seed``, ``block``: :func:`summary`'s. Returns
    ``{"root", "views", "view_names", "size", "up": {method: vector}, "up_angle_deg",
    "results": [{"config": {...}, **summary(...)}, ...]}``, the primary first. Other formats
    are read with their own options' defaults (``downscale``, ``response`` and
    ``angle_sense`` are the ``angles`` reader's)."""
    primary = {**PRIMARY, **(primary or {})}
    alternatives = ALTERNATIVES if alternatives is None else alternatives
    options: dict[str, Any] = {}
    if format == "angles":
        options = {
            "angle_sense": "up",
            "downscale": downscale,
            "response": response,
            "holdout_every": 0,
        }
    dataset = load_dataset(root, format, **options)
    views = sorted((v for vs in dataset.splits.values() for v in vs), key=lambda v: v.name)
    if not views:
        raise ValueError(f"{root}: no views")
    c2ws = np.stack([np.asarray(v.c2w.double().numpy()) for v in views])
    configs = _configs(primary, alternatives)
    ups = {m: world_up(c2ws, m) for m in sorted({c["up"] for c in configs})}
    grey = [_grey_stokes(v) for v in views]
    sums: dict[tuple[Any, ...], list[dict[str, float]]] = {}
    for cfg in configs:
        key = (cfg["region"], cfg["up"], cfg["frame"], cfg["dolp_min"])
        if key in sums:
            continue
        sums[key] = [
            view_sums(
                s,
                v.c2w,
                v.camera_intrinsics(),
                ups[cfg["up"]],
                region_mask(v.object_mask, cfg["region"], v.height, v.width),
                dolp_min=cfg["dolp_min"],
                frame=cfg["frame"],
                observed=obs,
            )
            for v, (s, obs) in zip(views, grey, strict=True)
        ]
    names = [v.name for v in views]
    results = []
    for cfg in configs:
        key = (cfg["region"], cfg["up"], cfg["frame"], cfg["dolp_min"])
        results.append(
            {
                "config": cfg,
                **summary(sums[key], names, bootstrap=bootstrap, seed=seed, block=block),
            }
        )
    return {
        "root": str(root),
        "format": format,
        "downscale": downscale,
        "response": response,
        "views": len(views),
        "view_names": names,
        "size": [views[0].width, views[0].height],
        "up": {m: [float(x) for x in u] for m, u in ups.items()},
        "up_angle_deg": (
            math.degrees(math.acos(min(1.0, float(ups["centres"] @ ups["mean"]))))
            if len(ups) == 2
            else None
        ),
        "results": results,
    }
