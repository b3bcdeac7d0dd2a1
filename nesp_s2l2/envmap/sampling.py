"""Bilinear sampling on the sphere: which source pixels, with which weights, per direction.

Backward mapping (paper Fig. 7): each target direction is mapped to continuous pixel
coordinates of the source format and interpolated bilinearly from the four surrounding pixel
centres. Neighbours are looked up ON THE SPHERE, not in a 2-D layout:

- equirect: columns wrap around in φ; above the first row (below the last) the neighbour is
  the same row on the opposite meridian (φ + π), i.e. across the pole.
- cubemap: each face is padded by one ring of "virtual" pixels that are the adjacent faces'
  edge pixels (the true neighbours on the sphere, found by folding the extended face plane over
  the cube edge). Those neighbours are not where the extended grid would put them, so a
  sample between the edge rows of two faces is weighted in the plane that bisects the two
  faces, where both edge rows project to one rectangular grid (mirror images), and a sample
  near a cube corner, where three faces meet, gets barycentric weights on the three pixels
  nearest the corner (projected onto the plane normal to the cube diagonal). Both reproduce
  linear functions exactly, so the sampling stays second-order accurate across seams.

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
    cubemap_directions,
    grid_shape,
)

__all__ = ["bilinear_neighbours", "pixel_coordinates", "cube_padded_index"]


def pixel_coordinates(fmt: str, res: int, dirs: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """Continuous pixel coordinates of viewing directions ``(N, 3)``.

    Pixel centres sit at integer coordinates. Returns ``(row, col)`` for equirect and
    ``(face, row, col)`` for cubemap (face an integer tensor), each ``(N,)`` float64 on the CPU
    (index bookkeeping; :func:`bilinear_neighbours` moves its results to ``dirs.device``).
    """
    d = dirs.detach().to("cpu", torch.float64)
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
    if fmt == "cubemap" and res < 2:
        raise ValueError(f"res: sampling a cubemap needs faces of at least 2 pixels, got {res}")
    # Index bookkeeping runs on the CPU in float64; results go back to the caller's device.
    idx, wts = _bilinear_neighbours_cpu(fmt, res, dirs.detach().to("cpu", torch.float64))
    return idx.to(dirs.device), wts.to(dirs.device)


def _bilinear_neighbours_cpu(
    fmt: str, res: int, dirs: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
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
    d = dirs.to(torch.float64)
    n = res
    table = cube_padded_index(res)
    idx = torch.zeros(d.shape[0], 4, dtype=torch.long)
    wts = torch.zeros(d.shape[0], 4, dtype=torch.float64)
    last = n - 1
    inside_r = (row >= 0) & (row <= last)
    inside_c = (col >= 0) & (col <= last)
    todo = torch.ones_like(inside_r)

    # Interior: the four pixels of one face, plain bilinear weights.
    m = inside_r & inside_c
    if bool(m.any()):
        i0 = torch.floor(row[m]).long().clamp(0, max(last - 1, 0))
        j0 = torch.floor(col[m]).long().clamp(0, max(last - 1, 0))
        fi, fj = row[m] - i0, col[m] - j0
        f = face[m]
        idx[m] = torch.stack(
            [table[f, i0 + a + 1, j0 + b + 1] for a, b in ((0, 0), (0, 1), (1, 0), (1, 1))], -1
        )
        wts[m] = torch.stack(((1 - fi) * (1 - fj), (1 - fi) * fj, fi * (1 - fj), fi * fj), -1)
        todo &= ~m

    # Seam bands: two pixels on this face, their two neighbours across the edge.
    for vertical_edge in (True, False):
        out = todo & (~inside_c if vertical_edge else ~inside_r)
        if not bool(out.any()):
            continue
        coord = (col if vertical_edge else row)[out]
        high = coord > last  # right (vertical edge) / bottom (horizontal edge)
        f = face[out]
        if vertical_edge:
            other = torch.where(high, 1.0, -1.0)[:, None] * CUBE_RIGHT[f]
            axis = CUBE_UP[f]
        else:
            other = torch.where(high, -1.0, 1.0)[:, None] * CUBE_UP[f]
            axis = CUBE_RIGHT[f]
        along, across = _band_coordinates(d[out], CUBE_FORWARD[f], other, axis, n)
        if vertical_edge:  # rows count downwards, against `up`
            along = last - along
        ok = (along >= 0) & (along <= last)
        sel = out.clone()
        sel[out] = ok
        if not bool(ok.any()):
            continue
        along, across, high, f = along[ok], across[ok], high[ok], f[ok]
        k0 = torch.floor(along).long().clamp(0, max(last - 1, 0))
        fk = along - k0
        edge = torch.where(high, torch.full_like(k0, last), torch.zeros_like(k0))
        ring = torch.where(high, torch.full_like(k0, n + 1), torch.zeros_like(k0))
        if vertical_edge:
            pix = [
                table[f, k0 + 1, edge + 1],
                table[f, k0 + 1, ring],
                table[f, k0 + 2, edge + 1],
                table[f, k0 + 2, ring],
            ]
        else:
            pix = [
                table[f, edge + 1, k0 + 1],
                table[f, ring, k0 + 1],
                table[f, edge + 1, k0 + 2],
                table[f, ring, k0 + 2],
            ]
        idx[sel] = torch.stack(pix, -1)
        wts[sel] = torch.stack(
            ((1 - fk) * (1 - across), (1 - fk) * across, fk * (1 - across), fk * across), -1
        )
        todo &= ~sel

    # Cube corners: the three pixels nearest the corner (one per face), barycentric weights.
    if bool(todo.any()):
        f = face[todo]
        bottom = row[todo] > last / 2
        right = col[todo] > last / 2
        ic = torch.where(bottom, torch.full_like(f, last), torch.zeros_like(f))
        jc = torch.where(right, torch.full_like(f, last), torch.zeros_like(f))
        ir = torch.where(bottom, torch.full_like(f, n + 1), torch.zeros_like(f))
        jr = torch.where(right, torch.full_like(f, n + 1), torch.zeros_like(f))
        pix = torch.stack(
            (table[f, ic + 1, jc + 1], table[f, ic + 1, jr], table[f, ir, jc + 1]), -1
        )
        src = cubemap_directions(res).reshape(-1, 3).to(d)
        corner_dir = (
            CUBE_FORWARD[f]
            + torch.where(right, 1.0, -1.0)[:, None] * CUBE_RIGHT[f]
            + torch.where(bottom, -1.0, 1.0)[:, None] * CUBE_UP[f]
        )
        lam = _barycentric(d[todo], src[pix], corner_dir)
        idx[todo] = torch.cat((pix, pix[:, :1]), -1)
        wts[todo] = torch.cat((lam, torch.zeros_like(lam[:, :1])), -1)
    return idx, wts


def _band_coordinates(
    d: torch.Tensor, fwd: torch.Tensor, other: torch.Tensor, axis: torch.Tensor, n: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Coordinates of directions near the edge between faces ``fwd`` and ``other``.

    Projected centrally onto the plane that bisects the two faces, the edge pixel rows of
    both faces are mirror images of each other: together one rectangular grid. Returns the
    continuous pixel index along ``axis``, ``(t + 1)/2·n − ½`` with t the face-plane
    coordinate that this face's edge pixels have there, and the fraction ``across`` ∈ [0, 1]
    from this face's edge row to the other face's.
    """
    a_edge = 1 - 1 / n  # plane coordinate of the edge pixel centres
    dm = (d * fwd).sum(-1) + (d * other).sum(-1)
    t = (d * axis).sum(-1) / dm * (1 + a_edge)
    x = ((d * other).sum(-1) - (d * fwd).sum(-1)) / dm
    half = (1 - a_edge) / (1 + a_edge)
    across = ((x + half) / (2 * half)).clamp(0, 1)
    return (t + 1) / 2 * n - 0.5, across


def _barycentric(d: torch.Tensor, pts: torch.Tensor, normal: torch.Tensor) -> torch.Tensor:
    """Barycentric weights of ``d`` (M, 3) in the triangle ``pts`` (M, 3, 3), all projected
    centrally onto the plane with ``normal`` (M, 3); clamped to a convex combination."""
    k = normal / normal.norm(dim=-1, keepdim=True)
    p = d / (d * k).sum(-1, keepdim=True)
    q = pts / (pts * k[:, None]).sum(-1, keepdim=True)
    e1, e2, h = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0], p - q[:, 0]
    n = torch.linalg.cross(e1, e2, dim=-1)
    nn = (n * n).sum(-1)
    l1 = (torch.linalg.cross(h, e2, dim=-1) * n).sum(-1) / nn
    l2 = (torch.linalg.cross(e1, h, dim=-1) * n).sum(-1) / nn
    lam = torch.stack((1 - l1 - l2, l1, l2), -1).clamp_min(0)
    return lam / lam.sum(-1, keepdim=True)
