"""Tabulated pBRDFs (nesp_s2l2.mueller_table): node reproduction, frame-free invariances,
second-order convergence, and the θφ-frame pole failure the frame-free lookup avoids.

Each test names the wrong implementation it is there to catch.
"""

from __future__ import annotations

import math

import pytest
import torch

from nesp_s2l2.frames import duff_frame
from nesp_s2l2.mueller_table import (
    FRAME_FIELDS,
    METHODS,
    DirectionGrid,
    MuellerTable,
    analytic_pbrdf,
    transport,
)
from nesp_s2l2.rotations import rot_x, rot_y, rot_z

D = torch.float64
WI0 = torch.tensor([math.sin(0.5), 0.0, math.cos(0.5)], dtype=D)
TILT = rot_y(0.7)  # normal 40° from world z: Duff plane and θφ pole inside the hemisphere


def _table(grid_out, field="theta_phi", to_world=TILT, storage="compact", grid_in=None):
    grid_in = DirectionGrid.single(WI0) if grid_in is None else grid_in
    return MuellerTable.from_function(
        analytic_pbrdf, grid_in, grid_out, field, to_world, storage=storage
    )


def _upper(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    d = torch.randn(n, 3, generator=g, dtype=D)
    d[:, 2] = d[:, 2].abs() + 0.05
    return d / torch.linalg.vector_norm(d, dim=-1, keepdim=True)


def _error(table, wi, wo, method, renormalize=False):
    """Frobenius error against the exact pBRDF, in the frames the lookup returns."""
    m, fi, fo = table.lookup(wi, wo, method, renormalize=renormalize)
    return torch.linalg.matrix_norm(m - analytic_pbrdf(wi, wo, fi, fo))


@pytest.mark.parametrize("storage", ["compact", "full"])
@pytest.mark.parametrize("field", FRAME_FIELDS)
def test_nodes_are_reproduced_by_every_method(field, storage):
    # Catches: wrong node ordering/flattening, θ/φ weights swapped, frames of the wrong side.
    grid_in = DirectionGrid(torch.tensor([0.0, 0.4, 0.9], dtype=D), torch.tensor([0.0, 2.0]))
    grid_out = DirectionGrid.hemisphere(5, 8)
    table = _table(grid_out, field, storage=storage, grid_in=grid_in)
    wi = grid_in.directions().reshape(-1, 3).repeat_interleave(grid_out.size, 0)
    wo = grid_out.directions().reshape(-1, 3).repeat(grid_in.size, 1)
    for method in METHODS:
        err = _error(table, wi, wo, method)
        assert float(err.max()) < 1e-13, (method, float(err.max()))


def test_frame_free_is_independent_of_storage_field_and_world_rotation():
    # Catches: M̃ built from world frames but read out with local ones (or vice versa), a
    # storage-field frame leaking into the frame-free result.
    grid_out = DirectionGrid.hemisphere(5, 8)
    wo = _upper(100)
    wi = WI0.expand_as(wo)
    probe = rot_x(0.3)  # requested frames: a Duff field tilted away from every table's
    f_in = probe.T @ duff_frame(-wi @ probe.T)
    f_out = probe.T @ duff_frame(wo @ probe.T)
    results = []
    for rotation in (torch.eye(3, dtype=D), TILT, rot_z(2.0) @ rot_x(-1.2)):
        for field in FRAME_FIELDS:
            table = _table(grid_out, field, rotation)
            for renormalize in (False, True):
                m = table.lookup(wi, wo, "frame_free", f_in, f_out, renormalize)[0]
                results.append((renormalize, m))
    for renormalize in (False, True):
        ms = [m for r, m in results if r == renormalize]
        assert max(float((m - ms[0]).abs().max()) for m in ms) < 1e-12
    # ... while the frame-based lookup does depend on the storage field (the test can fail).
    a = _table(grid_out, "theta_phi").lookup(wi, wo, "frame", f_in, f_out)[0]
    b = _table(grid_out, "duff").lookup(wi, wo, "frame", f_in, f_out)[0]
    assert float((a - b).abs().max()) > 1e-3


@pytest.mark.parametrize("renormalize", [False, True])
def test_compact_and_full_storage_agree(renormalize):
    # Catches: a transport applied on the wrong side, renormalization of the wrong block.
    grid_in = DirectionGrid(torch.tensor([0.2, 0.6], dtype=D), torch.tensor([0.0, 3.0]))
    grid_out = DirectionGrid.hemisphere(5, 8)
    wo = _upper(200, seed=1)
    wi = _upper(200, seed=2)
    args = dict(grid_in=grid_in, to_world=rot_x(0.4) @ TILT)
    compact = _table(grid_out, "duff", storage="compact", **args)
    full = _table(grid_out, "duff", storage="full", **args)
    for method in METHODS:
        ren = renormalize and method == "frame_free"
        a = compact.lookup(wi, wo, method, renormalize=ren)[0]
        b = full.lookup(wi, wo, method, renormalize=ren)[0]
        assert float((a - b).abs().max()) < 1e-13
    assert full.nbytes > 8 * compact.nbytes // 2


def test_requested_frames_follow_the_stokes_rotation_rule():
    # Catches: transports multiplied in the wrong order or inverted, for both methods.
    table = _table(DirectionGrid.hemisphere(6, 12), "theta_phi")
    wo = _upper(100, seed=3)
    wi = WI0.expand_as(wo)
    psi_i, psi_o = torch.linspace(0, 3, 100, dtype=D), torch.linspace(1, -2, 100, dtype=D)
    for method in METHODS:
        m, q_in, q_out = table.lookup(wi, wo, method)
        g_in, g_out = q_in @ rot_z(psi_i), q_out @ rot_z(psi_o)
        m_g = table.lookup(wi, wo, method, g_in, g_out)[0]
        expected = transport(q_out, g_out) @ m @ transport(g_in, q_in)
        assert float((m_g - expected).abs().max()) < 1e-13
        assert float((m_g - m).abs().max()) > 1e-3


def test_frame_free_converges_at_second_order():
    # Catches: nearest-node or otherwise first-order weights, φ not wrapping, θ weights
    # a renormalization that multiplies by λ.
    wo = _upper(200, seed=4)
    wi = WI0.expand_as(wo)
    errors = {False: [], True: []}
    for n in (5, 9, 17):
        table = _table(DirectionGrid.hemisphere(n, 4 * (n - 1)), "duff")
        for renormalize in (False, True):
            errors[renormalize].append(
                float(_error(table, wi, wo, "frame_free", renormalize).max())
            )
    for renormalize, e in errors.items():
        rates = [math.log2(e[k] / e[k + 1]) for k in range(len(e) - 1)]
        assert min(rates) > 1.6, (renormalize, e, rates)
    assert errors[True][-1] < errors[False][-1]


def test_theta_phi_frames_fail_near_the_pole_frame_free_does_not():
    # The world pole lies 40° off the normal, inside a grid cell: the θφ frames of that cell's
    # nodes differ by large angles. Catches a frame-free lookup that secretly used the stored
    # 4 × 4 entries, and a test set-up whose pole is not where it is claimed.
    table = _table(DirectionGrid.hemisphere(10, 36), "theta_phi")
    world_pole = TILT.T @ torch.tensor([0.0, 0.0, 1.0], dtype=D)
    g = torch.Generator().manual_seed(5)
    offsets = torch.randn(300, 3, generator=g, dtype=D) * math.radians(2.0)
    wo = world_pole + offsets - (offsets @ world_pole)[:, None] * world_pole
    wo = wo / torch.linalg.vector_norm(wo, dim=-1, keepdim=True)
    wi = WI0.expand_as(wo)
    frame_err = _error(table, wi, wo, "frame")
    free_err = _error(table, wi, wo, "frame_free")
    assert float(frame_err.median()) > 10 * float(free_err.median())
    assert float(free_err.max()) < 0.02


def test_theta_phi_pole_nodes_store_their_meridian_limit():
    # Untilted table: the grid's pole IS the world pole. With each pole node in the limit of
    # its own meridian the θφ-frame interpolation is smooth there; storing the φ = 0 frame at
    # every pole node (the plain field value) would make it fail in the cells at the pole.
    table = _table(DirectionGrid.hemisphere(10, 36), "theta_phi", torch.eye(3, dtype=D))
    g = torch.Generator().manual_seed(6)
    theta = torch.rand(300, generator=g, dtype=D) * math.radians(9.0) + 1e-3
    phi = torch.rand(300, generator=g, dtype=D) * 2 * math.pi
    wo = torch.stack((theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()), -1)
    wi = WI0.expand_as(wo)
    frame_err = _error(table, wi, wo, "frame")
    free_err = _error(table, wi, wo, "frame_free")
    assert float(frame_err.max()) < 3 * float(free_err.max()) + 1e-6


def test_grid_weights_wrap_in_phi_and_clamp_in_theta():
    # Catches: φ intervals not wrapping at 2π, θ extrapolating past the grid's last row.
    grid = DirectionGrid.hemisphere(4, 6)
    phi = 2 * math.pi - 0.1
    d = torch.tensor([[math.sin(0.3) * math.cos(phi), math.sin(0.3) * math.sin(phi), 0.95]])
    idx, w = grid.interpolation(d)
    assert set(int(i) % 6 for i in idx[0]) == {5, 0}
    assert float(w.sum()) == pytest.approx(1.0)
    below = torch.tensor([[1.0, 0.0, -0.5]], dtype=D)
    idx, w = grid.interpolation(below)
    rows = {int(i) // 6 for i, wk in zip(idx[0], w[0], strict=True) if wk > 0}
    assert rows == {3}


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda t, wi, wo: t.lookup(wi, wo, "nearest"), "method"),
        (lambda t, wi, wo: t.lookup(wi, wo, "frame", renormalize=True), "renormalize"),
        (lambda t, wi, wo: t.lookup(wi, wo, "frame_free", frame_out=duff_frame(wi)), "frame_out"),
        (lambda t, wi, wo: t.lookup(wi, wo[:2]), "wi, wo"),
    ],
)
def test_lookup_errors_name_the_bad_value(call, match):
    table = _table(DirectionGrid.hemisphere(3, 4), "duff")
    wo = _upper(3)
    with pytest.raises(ValueError, match=match):
        call(table, WI0.expand_as(wo), wo)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: DirectionGrid([0.0, 4.0], [0.0]), "theta"),
        (lambda: DirectionGrid([0.0, 1.0], [1.0, 0.5]), "phi"),
        (lambda: DirectionGrid([0.0, 1.0], [0.0, 7.0]), "phi"),
        (lambda: _table(DirectionGrid.hemisphere(3, 4), "polar"), "frame_field"),
        (lambda: _table(DirectionGrid.hemisphere(3, 4), storage="dense"), "storage"),
        (lambda: _table(DirectionGrid.hemisphere(3, 4), to_world=2 * TILT), "to_world"),
    ],
)
def test_construction_errors_name_the_bad_value(make, match):
    with pytest.raises(ValueError, match=match):
        make()
