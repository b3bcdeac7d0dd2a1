"""The tabulated-pBRDF sphere render (nesp_s2l2.experiments.mueller_render), library only.

Closed forms for a depolarizing Lambertian BRDF, agreement of all transports where nothing is
interpolated, the splatting table renderer against per-pair lookups, and the frame-free
render's independence of the per-point tangent frame, of the storage frame field and of a
global world rotation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from nesp_s2l2.experiments import mueller_render as mr
from nesp_s2l2.frames import duff_frame, theta_phi_frame
from nesp_s2l2.mueller import to_s2l2_mueller
from nesp_s2l2.mueller_table import DirectionGrid, MuellerTable

VIEW = mr.SphereView(width=8, height=8, supersample=1)
ENVS = [mr.rayleigh_env(), mr.rayleigh_env(sun=(-0.3, 0.6, 0.2), polarized=False)]


def _const_env(value: float):
    def env(d, f):
        s = torch.zeros(d.shape[0], 4, dtype=torch.float64)
        s[:, 0] = value
        return s

    return env


def _pixel_normals(view: mr.SphereView) -> torch.Tensor:
    d, _ = view.rays()
    hit, p = view.intersect(d)
    return (p[:, :, 0] - torch.tensor(view.center, dtype=torch.float64)) / view.radius


def test_lambert_constant_and_linear_environment_closed_forms():
    """Depolarizing Lambert albedo ρ: L_out = ρ L for a constant sky and
    ρ (1 + ⅔ a·n) for L(ω) = 1 + a·ω (kills a missing Δω or cosine, and a wrong hemisphere
    or sign of ω_i, which gives ρ (1 − ⅔ a·n))."""
    rho, a = 0.6, torch.tensor([0.3, -0.5, 0.4], dtype=torch.float64)

    def linear(d, f):
        s = torch.zeros(d.shape[0], 4, dtype=torch.float64)
        s[:, 0] = 1 + d @ a
        return s

    quad = mr.EnvQuadrature.equirect(48, [_const_env(2.0), linear])
    lambert = mr.analytic_pbrdf(albedo=rho, specular=0.0)
    img = mr.render_sphere(VIEW, quad, mr.exact_transport(lambert))
    mask = VIEW.interior_mask()
    n = _pixel_normals(VIEW)
    assert mask.sum() > 20
    np.testing.assert_allclose(img[0][mask][:, 0], rho * 2.0, rtol=2e-3)
    np.testing.assert_allclose(img[1][mask][:, 0], rho * (1 + 2 / 3 * (n[mask] @ a)), rtol=2e-3)
    assert float(img[..., 1:][:, mask].abs().max()) < 1e-12  # depolarizing
    assert float(img[:, ~VIEW.intersect(VIEW.rays()[0])[0][:, :, 0]].abs().max()) == 0.0


def _ff_exact(fn):
    def ff(wi, wo):
        f_in, f_out = theta_phi_frame(-wi), theta_phi_frame(wo)
        return to_s2l2_mueller(fn(wi, wo, f_in, f_out), f_in, f_out)

    return ff


def test_transports_agree_where_nothing_is_interpolated():
    """Exact M in the light's and camera frames, M̃ applied to S2L2 vectors, and exact M in
    Duff frames with Stokes rotated in and out: one result (kills a rotation taken the wrong
    way, the incident frame with z = +ω_i, a readout in the wrong frame)."""
    fn = mr.analytic_pbrdf()
    quad = mr.EnvQuadrature.equirect(12, ENVS)
    exact = mr.render_sphere(VIEW, quad, mr.exact_transport(fn))

    def duff_lookup(wi, wo):
        f_in, f_out = duff_frame(-wi), duff_frame(wo)
        return fn(wi, wo, f_in, f_out), f_in, f_out

    ff = mr.render_sphere(VIEW, quad, mr.frame_free_transport(_ff_exact(fn)))
    fr = mr.render_sphere(VIEW, quad, mr.frame_table_transport(duff_lookup))
    assert float(exact[..., 1:3].abs().max()) > 1e-2  # polarized, so frames matter
    torch.testing.assert_close(ff, exact, rtol=0, atol=1e-12)
    torch.testing.assert_close(fr, exact, rtol=0, atol=1e-12)


def test_frame_free_independent_of_tangent_frame_env_frames_and_world_rotation():
    """The exact frame-free render does not change when every point's tangent frame turns
    by a random angle, when the environment's world frames are another field, or when the
    whole scene is rotated (kills S2L2 of the incident light taken in WORLD frames while M̃
    is local, and frames not carried into the local frame)."""
    fn = mr.analytic_pbrdf()
    transport = mr.frame_free_transport(_ff_exact(fn))
    quad = mr.EnvQuadrature.equirect(12, ENVS)
    base = mr.render_sphere(VIEW, quad, transport)
    gen = torch.Generator().manual_seed(0)

    def random_tangent(n):
        return mr.tangent_frames(n, torch.rand(n.shape[0], generator=gen, dtype=torch.float64) * 7)

    turned = mr.render_sphere(VIEW, quad, transport, tangent=random_tangent)
    torch.testing.assert_close(turned, base, rtol=0, atol=1e-7)
    quad_duff = mr.EnvQuadrature.equirect(12, ENVS, frames="duff")
    torch.testing.assert_close(
        mr.render_sphere(VIEW, quad_duff, transport), base, rtol=0, atol=1e-12
    )

    c, s = math.cos(0.9), math.sin(0.9)
    rot = torch.tensor([[1.0, 0, 0], [0, c, -s], [0, s, c]], dtype=torch.float64)
    rot = rot @ torch.tensor([[c, -s, 0], [s, c, 0], [0, 0, 1.0]], dtype=torch.float64)

    def turn(v):
        return tuple((rot @ torch.tensor(v, dtype=torch.float64)).tolist())

    view_r = mr.SphereView(
        width=8,
        height=8,
        supersample=1,
        eye=turn(VIEW.eye),
        target=turn(VIEW.target),
        up=turn(VIEW.up),
        center=turn(VIEW.center),
    )
    envs_r = [
        mr.rayleigh_env(sun=turn((0.5, 0.2, 0.6))),
        mr.rayleigh_env(sun=turn((-0.3, 0.6, 0.2)), polarized=False),
    ]
    quad_r = mr.EnvQuadrature.equirect(12, envs_r, rotation=rot)

    def tangent_r(n):
        return rot @ mr.tangent_frames(n @ rot, "duff")

    rotated = mr.render_sphere(view_r, quad_r, transport, tangent=tangent_r)
    torch.testing.assert_close(rotated, base, rtol=0, atol=1e-9)
    assert float((base - turned).abs().max()) < float(base[..., 1:3].abs().max()) * 1e-5


@pytest.fixture(scope="module")
def tables():
    fn = mr.analytic_pbrdf()
    grid = DirectionGrid.hemisphere(5, 8)
    tilt = torch.tensor([[1.0, 0, 0], [0, 0.6, -0.8], [0, 0.8, 0.6]], dtype=torch.float64)
    return {
        "theta_phi": MuellerTable.from_function(fn, grid, grid, "theta_phi"),
        "duff": MuellerTable.from_function(fn, grid, grid, "duff"),
        "duff_tilted": MuellerTable.from_function(fn, grid, grid, "duff", to_world=tilt),
    }


@pytest.mark.parametrize(
    ("name", "method", "renorm"),
    [
        ("theta_phi", "frame", False),
        ("duff_tilted", "frame", False),
        ("theta_phi", "frame_free", False),
        ("duff_tilted", "frame_free", True),
    ],
)
def test_splatting_renderer_equals_per_pair_lookups(tables, name, method, renorm):
    """render_sphere_table (splat onto table nodes) = Σ of table.lookup per pair."""
    table = tables[name]
    quad = mr.EnvQuadrature.equirect(10, ENVS)
    if method == "frame":
        transport = mr.frame_table_transport(lambda wi, wo: table.lookup(wi, wo, "frame"))
    else:

        def transport(wi, wo, f_in, f_out, s):
            m = table.lookup(wi, wo, "frame_free", f_in, f_out, renorm)[0]
            return (m[:, None] @ s[..., None])[..., 0]

    per_pair = mr.render_sphere(VIEW, quad, transport)
    splat = mr.render_sphere_table(VIEW, quad, table, method, renorm, points_per_chunk=5)
    torch.testing.assert_close(splat, per_pair, rtol=0, atol=1e-12)


def test_frame_free_table_ignores_storage_field_and_node_aligned_tangent_turns(tables):
    """Turning every tangent frame by a multiple of the table's φ step maps nodes onto
    nodes: the frame-free table render is unchanged, and so is it for another (even a tilted)
    storage frame field; the Duff-frame 4 × 4 table is not (it is no rotation-equivariant
    field), which shows the check can fail."""
    quad = mr.EnvQuadrature.equirect(10, ENVS)
    base = mr.render_sphere_table(VIEW, quad, tables["theta_phi"], "frame_free")
    for name in ("duff", "duff_tilted"):
        other = mr.render_sphere_table(VIEW, quad, tables[name], "frame_free")
        torch.testing.assert_close(other, base, rtol=0, atol=1e-12)

    def turned(n):
        k = torch.arange(n.shape[0], dtype=torch.float64) % 5
        return mr.tangent_frames(n, k * 2 * math.pi / 8)

    ff = mr.render_sphere_table(VIEW, quad, tables["theta_phi"], "frame_free", tangent=turned)
    torch.testing.assert_close(ff, base, rtol=0, atol=1e-12)
    duff_a = mr.render_sphere_table(VIEW, quad, tables["duff_tilted"], "frame")
    duff_b = mr.render_sphere_table(VIEW, quad, tables["duff_tilted"], "frame", tangent=turned)
    assert float((duff_a - duff_b).abs().max()) > 1e-4


def test_psnr_and_seam_score():
    """PSNR against a known error; the seam score is < 1 for the reference itself, stays
    near 1 for a smooth change, and flags a step in s1 that a smooth image lacks."""
    yy, xx = np.meshgrid(np.linspace(-1, 1, 16), np.linspace(-1, 1, 16), indexing="ij")
    ref = np.stack((np.ones_like(xx), 0.1 * xx, 0.1 * yy, 0 * xx), -1)
    mask = np.ones((16, 16), bool)
    noisy = ref.copy()
    noisy[..., 0] += 0.01
    assert mr.stokes_psnr(noisy, ref, mask)["s0"] == pytest.approx(40.0)
    assert mr.stokes_psnr(ref, ref, mask)["all"] == float("inf")
    assert mr.seam_score(ref, ref, mask) < 1
    assert mr.seam_score(ref * 1.05, ref, mask) < 1.1
    seam = ref.copy()
    seam[:, 8:, 1] += 0.05  # a jump of 4× the neighbour step along one column
    assert mr.seam_score(seam, ref, mask) > 2
    mask[:, 8] = False  # the pairs across the step are not scored
    mask[:, 7] = False
    assert mr.seam_score(seam, ref, mask) < 1
    with pytest.raises(ValueError, match="mask"):
        mr.stokes_psnr(ref, ref, mask[:5])


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="supersample"):
        mr.SphereView(supersample=0)
    with pytest.raises(ValueError, match="method"):
        mr.render_sphere_table(VIEW, None, None, "nearest")
    with pytest.raises(ValueError, match="tangent"):
        mr.tangent_frames(torch.tensor([[0.0, 0.0, 1.0]]), "random")
