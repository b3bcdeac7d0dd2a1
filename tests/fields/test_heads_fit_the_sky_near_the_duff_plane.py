"""Direction-only experiment: fit a small MLP of the direction to the analytic Rayleigh sky
(continuous everywhere) through each head, and compare the error near the Duff plane (world
xy-plane) with the error elsewhere.

Expected: the S2L2 head has no frame and fits the band as well as the rest; the Duff heads
must represent a field that flips across the plane with a continuous network, so their
error concentrates in the band. Measured (seeds 0–2, 300 Adam steps, 2×48 MLP, PE L = 3;
ratio = band RMSE ÷ outside RMSE of (s1, s2)): s2l2 0.49–0.66, duff 3.0–3.2, duff_linear
5.9–6.8; band RMSE of duff / duff_linear ÷ that of s2l2: 20–40. Thresholds with margin:
s2l2 ratio ≤ 1.0 ("no worse near the plane than elsewhere"), duff and duff_linear ratio ≥ 2.0
and band RMSE ≥ 5× the S2L2 head's.
"""

from __future__ import annotations

import math

import pytest
import torch

from nesp_s2l2.fields.encodings import PositionalEncoding
from nesp_s2l2.fields.heads import build_head
from nesp_s2l2.fields.mlp import mlp
from nesp_s2l2.frames import camera_frame
from nesp_s2l2.sky import rayleigh_sky

# the fit behind both tests trains three heads (33 s on the loaded 2-core machine)
pytestmark = pytest.mark.slow

SUN = torch.nn.functional.normalize(torch.tensor([0.5, 0.3, 0.6]), dim=0)


def _directions(n: int, g: torch.Generator, max_elevation_deg: float | None = None):
    """Random ray directions d (into the sky), optionally within a band around z = 0."""
    d = torch.nn.functional.normalize(torch.randn(n, 3, generator=g), dim=-1)
    if max_elevation_deg is not None:
        el = (torch.rand(n, generator=g) * 2 - 1) * math.radians(max_elevation_deg)
        az = torch.rand(n, generator=g) * 2 * math.pi
        d = torch.stack((el.cos() * az.cos(), el.cos() * az.sin(), el.sin()), -1)
    up = torch.nn.functional.normalize(torch.randn(n, 3, generator=g), dim=-1)
    frames = camera_frame(d, up)  # arbitrary camera frames: the targets' frames
    return d, frames, rayleigh_sky(d, frames, SUN)[:, None, :]  # (n, 1, 4)


def fit_sky(head_name: str, steps: int = 300, seed: int = 0) -> dict[str, float]:
    """Train and return the (s1, s2) RMSE in the ±2° band of the Duff plane and outside ±10°."""
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    head = build_head(head_name, channels=1)
    enc = PositionalEncoding(3, 3)
    net = mlp(enc.out_dim, 48, 2, head.num_outputs)
    opt = torch.optim.Adam(net.parameters(), lr=5e-3)
    d, frames, target = _directions(2048, g)
    # A share of training directions near the plane, so the band is not under-sampled.
    db, fb, tb = _directions(512, g, max_elevation_deg=4.0)
    d, frames, target = torch.cat((d, db)), torch.cat((frames, fb)), torch.cat((target, tb))
    z = -d
    for i in range(steps):
        for group in opt.param_groups:
            group["lr"] = 5e-3 * (0.1 ** (i / steps))
        pred = head(net(enc(z)), z, frames)
        loss = ((pred - target) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    def rmse(d, frames, target):
        with torch.no_grad():
            pred = head(net(enc(-d)), -d, frames)
        return float(((pred - target)[..., 1:3] ** 2).mean().sqrt())

    band = rmse(*_directions(2000, g, max_elevation_deg=2.0))
    d, f, t = _directions(6000, g)
    outside = d[:, 2].abs() > math.sin(math.radians(10.0))
    return {"band": band, "outside": rmse(d[outside], f[outside], t[outside])}


@pytest.fixture(scope="module")
def errors() -> dict[str, dict[str, float]]:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny batches: threads only add synchronization on a busy CPU
    try:
        return {name: fit_sky(name) for name in ("s2l2", "duff", "duff_linear")}
    finally:
        torch.set_num_threads(threads)


def test_s2l2_head_is_no_worse_near_the_duff_plane(errors):
    e = errors["s2l2"]
    assert e["band"] <= 1.0 * e["outside"], e


@pytest.mark.parametrize("name", ["duff", "duff_linear"])
def test_duff_heads_are_clearly_worse_near_their_seam(errors, name):
    e = errors[name]
    assert e["band"] >= 2.0 * e["outside"], e
    assert e["band"] >= 5.0 * errors["s2l2"]["band"], (e, errors["s2l2"])
