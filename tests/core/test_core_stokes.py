"""nesp_s2l2.stokes against the polarization-ellipse parameterization, in closed form.

A Stokes vector of intensity s0, degree of polarization p, ellipticity angle χ and angle of
linear polarization ψ (measured from the frame's x towards y) is
s0·(1, p cos2χ cos2ψ, p cos2χ sin2ψ, p sin2χ); each helper must return its parameter.
"""

from __future__ import annotations

import math

import torch

from nesp_s2l2.frames import rotate_stokes
from nesp_s2l2.rotations import rot_z
from nesp_s2l2.stokes import (
    aolp,
    degree_of_linear_polarization,
    degree_of_polarization,
    ellipticity_angle,
    polarized_intensity,
    project_physical,
)

G = torch.Generator().manual_seed(0)


def _ellipse(n: int = 200):
    s0 = 0.1 + 2 * torch.rand(n, generator=G, dtype=torch.float64)
    p = torch.rand(n, generator=G, dtype=torch.float64)
    chi = (torch.rand(n, generator=G, dtype=torch.float64) - 0.5) * 0.98 * math.pi / 2
    psi = (torch.rand(n, generator=G, dtype=torch.float64) - 0.5) * 0.98 * math.pi
    c = p * torch.cos(2 * chi)
    s = s0[:, None] * torch.stack(
        (
            torch.ones_like(p),
            c * torch.cos(2 * psi),
            c * torch.sin(2 * psi),
            p * torch.sin(2 * chi),
        ),
        dim=-1,
    )
    return s, s0, p, chi, psi


def test_helpers_return_the_ellipse_parameters():
    s, s0, p, chi, psi = _ellipse()
    torch.testing.assert_close(aolp(s), psi)
    torch.testing.assert_close(ellipticity_angle(s), chi)
    torch.testing.assert_close(degree_of_polarization(s), p)
    torch.testing.assert_close(degree_of_linear_polarization(s), p * torch.cos(2 * chi).abs())
    torch.testing.assert_close(polarized_intensity(s), s0 * p)


def test_aolp_follows_a_frame_rotation():
    # The same light in the frame turned by α about the ray: its AoLP is ψ − α (mod π).
    s, _, _, _, psi = _ellipse(50)
    frame = torch.eye(3, dtype=torch.float64).expand(50, 3, 3)
    for alpha in (0.3, -1.1, 2.0):
        turned = frame @ rot_z(torch.tensor(alpha, dtype=torch.float64))
        angle = aolp(rotate_stokes(s, frame, turned))
        diff = (angle - (psi - alpha) + math.pi / 2) % math.pi - math.pi / 2
        assert float(diff.abs().max()) < 1e-12, alpha


def test_unpolarized_and_dark_light():
    s = torch.tensor([[1.0, 0, 0, 0], [0.0, 0, 0, 0]], dtype=torch.float64)
    for fn in (aolp, ellipticity_angle, degree_of_polarization, degree_of_linear_polarization):
        assert fn(s).tolist() == [0.0, 0.0], fn.__name__


def test_project_physical():
    s, _, _, _, _ = _ellipse(20)
    torch.testing.assert_close(project_physical(s), s)  # valid vectors stay as they are
    over = s * torch.tensor([1.0, 3.0, 3.0, 3.0], dtype=torch.float64)  # DoP up to 3
    fixed = project_physical(over)
    torch.testing.assert_close(fixed[:, 0], over[:, 0])
    dop = degree_of_polarization(fixed)
    assert float(dop.max()) <= 1 + 1e-12
    polarized = degree_of_polarization(over) > 1
    torch.testing.assert_close(dop[polarized], torch.ones_like(dop[polarized]))
    # the polarization state (direction of (s1, s2, s3)) is kept
    unit = torch.nn.functional.normalize(over[:, 1:], dim=-1)
    torch.testing.assert_close(torch.nn.functional.normalize(fixed[:, 1:], dim=-1), unit)
    negative = project_physical(torch.tensor([-1.0, 0.5, 0.0, 0.0], dtype=torch.float64))
    assert negative.tolist() == [0.0, 0.0, 0.0, 0.0]
