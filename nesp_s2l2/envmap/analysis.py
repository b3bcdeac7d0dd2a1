"""Seam diagnostics for cubemaps: steps and gradients across face edges (paper Sec. 5.3).

A cubemap's faces meet along 12 cube edges. For every edge pixel, :func:`cube_seam_pairs`
gives its neighbour on the sphere across the seam (from the padded neighbour table of
:mod:`nesp_s2l2.envmap.sampling`) and, for comparison, its neighbour one pixel further inside
the same face, and the next pair inside (one pixel away from the boundary). A quantity that is
continuous over the sphere steps across the seam about as much as one pixel away; a quantity
expressed in a frame field that jumps at the seam (the raw per-face Stokes parameters) does not.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from nesp_s2l2.envmap.grids import grid
from nesp_s2l2.envmap.sampling import cube_padded_index
from nesp_s2l2.s2l2 import from_s2l2, to_s2l2

__all__ = ["cube_seam_pairs", "seam_step_ratio", "seam_gradient_stats", "cube_quantities"]


def cube_seam_pairs(res: int) -> dict[str, torch.Tensor]:
    """Flat-index pixel pairs straddling, and next to, the cube face seams.

    Returns a dict of ``(P,)`` long tensors: ``edge`` (the face's edge pixel), ``across`` (its
    neighbour on the adjacent face), ``inner`` (one pixel inside from ``edge``) and ``inner2``
    (two pixels inside). Pairs (edge, across) straddle a seam; (inner, inner2) sit one pixel
    away from it. Each seam pair is listed once from each side.
    """
    if res < 3:
        raise ValueError(f"res: need faces of at least 3 pixels, got {res}")
    table = cube_padded_index(res)
    n = res
    edge, across, inner, inner2 = [], [], [], []
    k = torch.arange(1, n + 1)
    for f in range(6):
        t = table[f]
        # (ring slice, edge slice, inner slice, inner2 slice) for top, bottom, left, right.
        sides = (
            (t[0, k], t[1, k], t[2, k], t[3, k]),
            (t[n + 1, k], t[n, k], t[n - 1, k], t[n - 2, k]),
            (t[k, 0], t[k, 1], t[k, 2], t[k, 3]),
            (t[k, n + 1], t[k, n], t[k, n - 1], t[k, n - 2]),
        )
        for ring, e, i1, i2 in sides:
            across.append(ring)
            edge.append(e)
            inner.append(i1)
            inner2.append(i2)
    return {
        "edge": torch.cat(edge),
        "across": torch.cat(across),
        "inner": torch.cat(inner),
        "inner2": torch.cat(inner2),
    }


def cube_quantities(cube: Any) -> dict[str, torch.Tensor]:
    """Per-pixel quantities compared in Fig. 12, flattened to ``(6·n·n, C, K)``.

    ``s0`` (K = 1); ``s12`` (s1, s2 in the cube faces' camera frames, K = 2); ``r`` (S2L2
    r1..r10, K = 10); ``r_full`` (all 12 S2L2 parameters).
    """
    c = torch.as_tensor(np.asarray(cube), dtype=torch.float64)
    n = c.shape[1]
    _, frames = grid("cubemap", n)
    flat = c.reshape(6 * n * n, c.shape[-2], 4)
    fr = frames.reshape(-1, 3, 3)
    r = to_s2l2(flat, fr[:, None], validate=False)
    return {"s0": flat[..., :1], "s12": flat[..., 1:3], "r": r[..., 1:11], "r_full": r}


def _step(q: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Per-pair norm of the difference over the K components: ``(P, C)``."""
    return torch.linalg.vector_norm(q[a] - q[b], dim=-1)


def seam_step_ratio(cube: Any) -> dict[str, float]:
    """Mean step across the face seams divided by the mean step one pixel away.

    For ``s0``, raw ``s12``, S2L2 ``r`` (r1..r10) and ``s12_s2l2`` (both pixels' S2L2
    parameters read back in the edge pixel's frame). ≈ 1 for a continuous quantity; the raw
    per-face Stokes parameters jump at the seams. Pixels whose steps are all zero (e.g. black
    regions) still count; the ratio is of means over all pairs and channels.
    """
    q = cube_quantities(cube)
    p = cube_seam_pairs(np.asarray(cube).shape[1])
    n = np.asarray(cube).shape[1]
    _, frames = grid("cubemap", n)
    fr = frames.reshape(-1, 3, 3)
    out = {}
    for name in ("s0", "s12", "r"):
        seam = _step(q[name], p["edge"], p["across"]).mean()
        away = _step(q[name], p["inner"], p["inner2"]).mean()
        out[name] = float(seam / away)
    r = q["r_full"]

    def read_in(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        fa = fr[a][:, None]
        return (from_s2l2(r[a], fa, validate=False) - from_s2l2(r[b], fa, validate=False))[
            ..., 1:3
        ].norm(dim=-1)

    out["s12_s2l2"] = float(
        read_in(p["edge"], p["across"]).mean() / read_in(p["inner"], p["inner2"]).mean()
    )
    return out


def seam_gradient_stats(cube: Any) -> dict[str, tuple[float, float]]:
    """Fig. 12(b): std of gradient norms at face-boundary pixels vs one pixel away.

    The gradient at a pixel is the forward difference towards the pixel across the seam
    (boundary) or the corresponding difference one pixel inside (away); its norm is the
    Frobenius norm over colour channels and components. Returned per quantity as
    ``(std at boundary, std one pixel away)`` for ``s0``, ``s12`` (cube frames), ``r``
    (S2L2 r1..r10) and ``s12_s2l2`` (S2L2 mapped back, both pixels read in one frame).
    """
    q = cube_quantities(cube)
    n = np.asarray(cube).shape[1]
    p = cube_seam_pairs(n)
    _, frames = grid("cubemap", n)
    fr = frames.reshape(-1, 3, 3)
    out: dict[str, tuple[float, float]] = {}
    for name in ("s0", "s12", "r"):
        at = torch.linalg.vector_norm(
            (q[name][p["edge"]] - q[name][p["across"]]).flatten(1), dim=-1
        )
        away = torch.linalg.vector_norm(
            (q[name][p["inner"]] - q[name][p["inner2"]]).flatten(1), dim=-1
        )
        out[name] = (float(at.std()), float(away.std()))
    r = q["r_full"]

    def grad(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        fa = fr[a][:, None]
        d = from_s2l2(r[a], fa, validate=False) - from_s2l2(r[b], fa, validate=False)
        return torch.linalg.vector_norm(d[..., 1:3].flatten(1), dim=-1)

    at, away = grad(p["edge"], p["across"]), grad(p["inner"], p["inner2"])
    out["s12_s2l2"] = (float(at.std()), float(away.std()))
    return out
