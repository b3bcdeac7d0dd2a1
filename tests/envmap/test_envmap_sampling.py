"""Spherical bilinear sampling: neighbours across cube seams and across the poles."""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.envmap import grid
from nesp_s2l2.envmap.sampling import bilinear_neighbours, cube_padded_index


def _random_dirs(n: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    d = torch.randn(n, 3, generator=g, dtype=torch.float64)
    return d / d.norm(dim=-1, keepdim=True)


@pytest.mark.parametrize("res", [2, 5, 16])
def test_cube_ring_holds_true_sphere_neighbours(res: int) -> None:
    """Every ring pixel is the nearest pixel on the sphere to the extrapolated pixel centre."""
    dirs, _ = grid("cubemap", res)
    flat = dirs.reshape(-1, 3)
    table = cube_padded_index(res)
    from nesp_s2l2.envmap.grids import CUBE_FORWARD, CUBE_RIGHT, CUBE_UP

    k = torch.arange(-1, res + 1, dtype=torch.float64)
    a = (2 * (k + 0.5) / res - 1)[None, :].expand(res + 2, res + 2)
    b = (1 - 2 * (k + 0.5) / res)[:, None].expand(res + 2, res + 2)
    for f in range(6):
        virtual = CUBE_FORWARD[f] + a[..., None] * CUBE_RIGHT[f] + b[..., None] * CUBE_UP[f]
        virtual = virtual / virtual.norm(dim=-1, keepdim=True)
        nearest = (virtual.reshape(-1, 3) @ flat.T).argmax(-1).reshape(res + 2, res + 2)
        ring = torch.ones(res + 2, res + 2, dtype=torch.bool)
        ring[1:-1, 1:-1] = False
        corners = torch.zeros_like(ring)
        corners[0, 0] = corners[0, -1] = corners[-1, 0] = corners[-1, -1] = True
        edge = ring & ~corners
        assert torch.equal(table[f][edge], nearest[edge])
        assert bool((table[f][corners] == -1).all())
        assert torch.equal(table[f][1:-1, 1:-1].flatten(), torch.arange(res * res) + f * res * res)


def test_cube_adjacency_is_symmetric() -> None:
    res = 6
    table = cube_padded_index(res)
    pairs = set()
    for f in range(6):
        inner = table[f, 1:-1, 1:-1]
        sides = [
            (table[f, 0, 1:-1], inner[0]),
            (table[f, -1, 1:-1], inner[-1]),
            (table[f, 1:-1, 0], inner[:, 0]),
            (table[f, 1:-1, -1], inner[:, -1]),
        ]
        for ring, edge in sides:
            pairs |= {(int(e), int(r)) for e, r in zip(edge, ring, strict=True)}
    assert len(pairs) == 6 * 4 * res
    assert all((r, e) in pairs for e, r in pairs)


@pytest.mark.parametrize("fmt", ["equirect", "cubemap"])
def test_weights_and_pixel_centres(fmt: str) -> None:
    res = 9
    dirs, _ = grid(fmt, res)
    idx, w = bilinear_neighbours(fmt, res, _random_dirs(5000))
    assert bool((w >= -1e-15).all())
    assert torch.allclose(w.sum(-1), torch.ones(5000, dtype=torch.float64))
    assert int(idx.min()) >= 0 and int(idx.max()) < dirs[..., 0].numel()
    # At a pixel centre all weight falls on that pixel.
    flat = dirs.reshape(-1, 3)
    idx, w = bilinear_neighbours(fmt, res, flat)
    best = idx.gather(1, w.argmax(-1, keepdim=True)).squeeze(1)
    assert torch.equal(best, torch.arange(flat.shape[0]))
    assert torch.allclose(w.max(-1).values, torch.ones(flat.shape[0], dtype=torch.float64))


@pytest.mark.parametrize("fmt", ["equirect", "cubemap"])
def test_neighbours_are_near_on_the_sphere(fmt: str) -> None:
    """All four neighbours lie within ~1.5 pixels of the target, also at seams and poles."""
    res = 12
    dirs, _ = grid(fmt, res)
    flat = dirs.reshape(-1, 3)
    targets = _random_dirs(20000, seed=1)
    poles = torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1e-3, 0.0, 1.0]]).double()
    targets = torch.cat((targets, poles / poles.norm(dim=-1, keepdim=True)))
    idx, w = bilinear_neighbours(fmt, res, targets)
    angle = torch.acos((flat[idx] * targets[:, None]).sum(-1).clamp(-1, 1))
    pixel = (torch.pi / res) if fmt == "equirect" else (2 / res)
    used = w > 1e-12
    assert float(angle[used].max()) < 1.5 * pixel


@pytest.mark.parametrize("fmt", ["equirect", "cubemap"])
def test_bilinear_is_second_order(fmt: str) -> None:
    """A smooth scalar on the sphere is reproduced with error ∝ h² (h the pixel size)."""

    def f(d: torch.Tensor) -> torch.Tensor:
        return torch.sin(2 * d[..., 0]) + d[..., 1] * d[..., 2] + 0.5 * d[..., 2] ** 2

    targets = _random_dirs(20000, seed=2)
    errors = []
    for res in (16, 32, 64):
        dirs, _ = grid(fmt, res)
        values = f(dirs.reshape(-1, 3))
        idx, w = bilinear_neighbours(fmt, res, targets)
        errors.append(float(((values[idx] * w).sum(-1) - f(targets)).abs().max()))
    assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0, errors
