"""Bilinear sampling on the sphere: which source pixels, with which weights, per direction.

Backward mapping (paper Fig. 7): each target direction is mapped to continuous pixel
coordinates of the source format and interpolated bilinearly from the four surrounding pixel
centres. Neighbours are looked up ON THE SPHERE, not in a 2-D layout:

- equirect: columns wrap around in φ; above the first row (below the last) the neighbour is
  the same row on the opposite meridian (φ + π), i.e. across the pole.
- cubemap: each face is padded by one ring of "virtual" pixels that are the adjacent faces'
  edge pixels (the true neighbours on the sphere, found by folding the extended face plane over
  the cube edge). The three faces meeting at a cube corner leave the corner of the ring
  empty; its weight is shared equally by the other three neighbours.

Everything returns flat indices into the source grid (``grid_shape(fmt, res)`` flattened) so
that the caller can gather any per-pixel quantity (Stokes, S2L2 parameters, directions).
"""

from __future__ import annotations

import functools
import math

import torch

from nesp_s2l2.envmap.grids import (
    CUBE_FORWARD,
    CUBE_RIGHT,
    CUBE_UP,
    cube_face_of,
    grid_shape,
)

__all__ = ["bilinear_neighbours", "pixel_coordinates", "cube_padded_index"]


def pixel_coordinates(fmt: str, res: int, dirs: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """Continuous pixel coordinates of viewing directions ``(N, 3)``.

    Pixel centres sit at integer coordinates. Returns ``(row, col)`` for equirect and
    ``(face, row, col)`` for cubemap (face an integer tensor), each ``(N,)``.
    """
    d = dirs.to(torch.float64)
    if fmt == "equirect":
        rho = torch.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
        theta = torch.atan2(rho, d[:, 2])
        phi = torch.atan2(d[:, 1], d[:, 0])
        row = theta / math.pi * res - 0.5
        col = (phi + math.pi) / (2 * math.pi) * (2 * res) - 0.5
        return row, col
    if fmt == "cubemap":
        face = cube_face_of(d)
        along = (d * CUBE_FORWARD[face]).sum(-1)
        a = (d * CUBE_RIGHT[face]).sum(-1) / along
        b = (d * CUBE_UP[face]).sum(-1) / along
        col = (a + 1) / 2 * res - 0.5
        row = (1 - b) / 2 * res - 0.5
        return face, row, col
    raise ValueError(f"src_fmt: cannot sample from format {fmt!r}; expected equirect or cubemap")


@functools.lru_cache(maxsize=8)
def cube_padded_index(res: int) -> torch.Tensor:
    """``(6, n + 2, n + 2)`` flat source index of every pixel of the padded faces.

    Entry ``[f, i + 1, j + 1]`` is the pixel at row i, column j of face f for 0 ≤ i, j < n;
    on the one-pixel ring around the face it is the adjacent face's edge pixel that neighbours
    (i, j) on the sphere; −1 at the four ring corners (three faces meet there).
    """
    n = res
    k = torch.arange(-1, n + 1, dtype=torch.float64)
    a = (2 * (k + 0.5) / n - 1)[None, :].expand(n + 2, n + 2)  # column coordinate
    b = (1 - 2 * (k + 0.5) / n)[:, None].expand(n + 2, n + 2)  # row coordinate
    table = torch.full((6, n + 2, n + 2), -1, dtype=torch.long)
    inner = torch.arange(6 * n * n).reshape(6, n, n)
    table[:, 1:-1, 1:-1] = inner
    for f in range(6):
        fwd, right, up = CUBE_FORWARD[f], CUBE_RIGHT[f], CUBE_UP[f]
        out_a, out_b = a.abs() > 1, b.abs() > 1
        edge = out_a ^ out_b
        # Fold the extended face plane over the edge: overshoot δ beyond the edge becomes a
        # step δ back along -fwd on the adjacent face (which lies along ±right or ±up).
        over = torch.where(out_a, a.abs() - 1, b.abs() - 1)
        a_f = torch.where(out_a, torch.sign(a), a)
        b_f = torch.where(out_b, torch.sign(b), b)
        q = (1 - over)[..., None] * fwd + a_f[..., None] * right + b_f[..., None] * up
        q = q[edge]
        face = cube_face_of(q)
        along = (q * CUBE_FORWARD[face]).sum(-1)
        col = ((q * CUBE_RIGHT[face]).sum(-1) / along + 1) / 2 * n - 0.5
        row = (1 - (q * CUBE_UP[face]).sum(-1) / along) / 2 * n - 0.5
        ci, ri = torch.round(col).long(), torch.round(row).long()
        err = max(float((col - ci).abs().max()), float((row - ri).abs().max()))
        if err > 1e-6 or bool((face == f).any()):  # a geometric impossibility: fail loudly
            raise RuntimeError(f"cube seam folding missed pixel centres (err {err:g})")
        table[f][edge] = inner[face, ri, ci]
    return table


def bilinear_neighbours(
    fmt: str, res: int, dirs: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The four source pixels around each viewing direction and their bilinear weights.

    Args:
        fmt: source format, ``"equirect"`` or ``"cubemap"``.
        res: source resolution (equirect height or cube face size).
        dirs: ``(N, 3)`` unit viewing directions.

    Returns:
        ``(index (N, 4) long, weight (N, 4) float64)``: flat indices into the source grid
        (``grid_shape(fmt, res)`` flattened) and weights that sum to 1.
    """
    grid_shape(fmt, res)  # validates fmt and res
    if fmt == "equirect":
        row, col = pixel_coordinates(fmt, res, dirs)
        width = 2 * res
        i0 = torch.floor(row).long()
        j0 = torch.floor(col).long()
        fi, fj = row - i0, col - j0
        idx, wts = [], []
        for di, dj in ((0, 0), (0, 1), (1, 0), (1, 1)):
            i, j = i0 + di, j0 + dj
            across = (i < 0) | (i >= res)  # across the pole: same ring, opposite meridian
            i = torch.where(i < 0, -1 - i, torch.where(i >= res, 2 * res - 1 - i, i))
            j = torch.remainder(torch.where(across, j + res, j), width)
            idx.append(i * width + j)
            wts.append((fi if di else 1 - fi) * (fj if dj else 1 - fj))
        return torch.stack(idx, -1), torch.stack(wts, -1)
    face, row, col = pixel_coordinates(fmt, res, dirs)
    row = row.clamp(-0.5, res - 0.5)
    col = col.clamp(-0.5, res - 0.5)
    i0 = torch.floor(row).long().clamp(-1, res - 1)
    j0 = torch.floor(col).long().clamp(-1, res - 1)
    fi, fj = row - i0, col - j0
    table = cube_padded_index(res).to(dirs.device)
    idx = torch.stack(
        [table[face, i0 + di + 1, j0 + dj + 1] for di, dj in ((0, 0), (0, 1), (1, 0), (1, 1))],
        -1,
    )
    wts = torch.stack(
        [
            (fi if di else 1 - fi) * (fj if dj else 1 - fj)
            for di, dj in ((0, 0), (0, 1), (1, 0), (1, 1))
        ],
        -1,
    )
    corner = idx < 0  # at most one per sample: share its weight among the other three
    if bool(corner.any()):
        share = (wts * corner).sum(-1, keepdim=True) / 3
        wts = torch.where(corner, torch.zeros_like(wts), wts + share * corner.any(-1, True))
        idx = torch.where(corner, idx.clamp_min(0).max(-1, keepdim=True).values, idx)
    return idx, wts
