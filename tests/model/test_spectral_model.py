"""Wavelength-conditioned (spectral) models: the wavelength axis through sampling, compositing,
background and head, in closed form; the field's wavelength input; the range and unit checks.

The closed form is that of tests/model/test_pipeline_physics.py with a field whose raw outputs
also depend on the wavelength: raw = a + B z + c · sin(λ / 37 nm). Each ray carries its own
wavelengths (N, m); the model must return, per (ray, wavelength), the Stokes vector of that
ray's composite at that wavelength. A model that mixed up the wavelength axis with the rays or
the components, gave the background another wavelength, or read the camera frame of another
ray, fails.
"""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from nesp_s2l2.fields.heads import HEAD_NAMES
from nesp_s2l2.fields.mlp import RadianceField
from nesp_s2l2.frames import camera_frame, duff_frame, rotate_stokes, theta_phi_frame
from nesp_s2l2.model.pipeline import build_model
from nesp_s2l2.train.config import ModelConfig, SamplerConfig, config_from_dict

SIGMA = 0.7
BANDS = [450.0, 500.0, 550.0, 650.0]


class _SpectralRayConstantField(nn.Module):
    """σ constant; raw = a + B z + c sin(λ / 37): constant along a ray, varies with λ."""

    spectral = True
    wavelength_in_trunk = False

    def __init__(self, num_outputs: int, seed: int) -> None:
        super().__init__()
        g = torch.Generator().manual_seed(seed)
        self.a = torch.randn(num_outputs, generator=g, dtype=torch.float64)
        self.b = torch.randn(3, num_outputs, generator=g, dtype=torch.float64)
        self.c = torch.randn(num_outputs, generator=g, dtype=torch.float64)

    def raw(self, z: torch.Tensor, nm: torch.Tensor) -> torch.Tensor:
        """``(N, 3)``, ``(N, m)`` → ``(N, m, outputs)``."""
        return (self.a + z @ self.b).unsqueeze(-2) + torch.sin(nm / 37.0).unsqueeze(-1) * self.c

    def density(self, positions: torch.Tensor, wavelengths=None) -> torch.Tensor:
        return torch.full(positions.shape[:-1], SIGMA, dtype=positions.dtype)

    def forward(self, positions, z, nm):
        return self.density(positions), self.raw(z, nm.double())


class _Background(_SpectralRayConstantField):
    def forward(self, z, nm):
        return self.raw(z, nm.double())


def _model(head: str, **model_keys):
    cfg = ModelConfig(head=head, width=8, depth=1, skip=None, view_width=8, spectral=True)
    for key, value in model_keys.items():
        setattr(cfg, key, value)
    return build_model(
        cfg,
        SamplerConfig(num_samples=7, occupancy=False, box_padding=0.0),
        torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]),
        1,
        BANDS,
    ).double()


def _rays(n: int = 200):
    g = torch.Generator().manual_seed(0)
    d = nn.functional.normalize(torch.randn(n, 3, generator=g, dtype=torch.float64), dim=-1)
    up = nn.functional.normalize(torch.randn(n, 3, generator=g, dtype=torch.float64), dim=-1)
    nm = 450.0 + 200.0 * torch.rand(n, 3, generator=g, dtype=torch.float64)  # per ray
    return -4.0 * d, d, camera_frame(d, up), nm


def _s2l2_inverse(r: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
    """docs/conventions.md: s1 + i s2 = Σ_m (r_{2m+5} + i r_{2m+6}) · ₂Y₂ₘ(F)/K, pole-free form."""
    m = (frames[..., :, 0] + 1j * frames[..., :, 1]) / math.sqrt(2)
    a, b, mz = m[..., 0] - 1j * m[..., 1], m[..., 0] + 1j * m[..., 1], m[..., 2]
    y = torch.stack((a * a / 2, a * mz, math.sqrt(1.5) * mz * mz, -b * mz, b * b / 2), -1)
    coeff = r[..., 1:11:2] + 1j * r[..., 2:11:2]  # (N, m, 5)
    c = (coeff * y[:, None, :]).sum(-1)
    return torch.stack((r[..., 0], c.real, c.imag, r[..., 11]), dim=-1)


@pytest.mark.parametrize("head", HEAD_NAMES)
def test_spectral_forward_is_the_closed_form_per_wavelength(head):
    model = _model(head)
    model.field = _SpectralRayConstantField(model.head.num_outputs, 1)
    model.background = _Background(model.head.num_outputs, 2)
    origins, d, frames, nm = _rays()
    with torch.no_grad():
        out, stats = model(origins, d, frames, wavelengths=nm)
    z = -d
    trans = torch.exp(-SIGMA * 2.0 / d.abs().amax(-1))[:, None, None]
    zm = z[:, None, :]
    lin = (1 - trans) * model.head.linear(model.field.raw(z, nm), zm) + trans * model.head.linear(
        model.background.raw(z, nm), zm
    )  # (N, m, K)
    if head == "s2l2":
        expected = _s2l2_inverse(lin, frames)
    else:
        world = (theta_phi_frame if head == "theta_phi" else duff_frame)(z)
        expected = rotate_stokes(lin, world[:, None], frames[:, None])  # validates z
    assert out.shape == (len(d), 3, 4)
    torch.testing.assert_close(stats["linear"], lin.flatten(-2), rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(out, expected, rtol=1e-10, atol=1e-12)
    # the wavelength matters: the same rays at other wavelengths give other light
    with torch.no_grad():
        other, _ = model(origins, d, frames, wavelengths=nm.flip(-1))
    assert float((other - out).abs().max()) > 1e-2


def _field(in_trunk: bool = False) -> RadianceField:
    torch.manual_seed(0)
    return RadianceField(
        12,
        3,
        2,
        width=16,
        depth=2,
        skip=1,
        view_width=8,
        wavelength_frequencies=3,
        wavelength_in_trunk=in_trunk,
    ).double()


def test_view_branch_wavelength_input_is_one_linear_layer_on_the_concatenation():
    field = _field()
    g = torch.Generator().manual_seed(1)
    x = torch.rand(50, 3, generator=g, dtype=torch.float64) * 2 - 1
    d = nn.functional.normalize(torch.randn(50, 3, generator=g, dtype=torch.float64), dim=-1)
    nm = torch.tensor([[480.0, 530.0, 610.0]], dtype=torch.float64).expand(50, -1)
    with torch.no_grad():
        sigma, raw = field(x, d, nm)
        # one view layer on [features, PE(d), PE(λ)] with the two weight blocks side by side
        first, _, last = field.view
        joint = nn.Linear(first.in_features + field.view_wavelength.in_features, first.out_features)
        joint = joint.double()
        joint.weight.copy_(torch.cat((first.weight, field.view_wavelength.weight), dim=1))
        joint.bias.copy_(first.bias)
        feature = field.density_feature(field._trunk(x, None))[..., 1:]
        for j in range(3):
            lam = field.wavelength_encoding(nm[:, j])
            h = torch.cat((feature, field.dir_encoding(d), lam), dim=-1)
            torch.testing.assert_close(raw[:, j], last(torch.relu(joint(h))))
            # each wavelength alone gives the same outputs (no mixing across the axis)
            torch.testing.assert_close(field(x, d, nm[:, j : j + 1])[1][:, 0], raw[:, j])
        # the geometry does not depend on the wavelength
        torch.testing.assert_close(field.density(x), sigma)
    assert float((raw[:, 0] - raw[:, 2]).abs().max()) > 1e-3


def test_wavelength_in_the_trunk_makes_the_density_spectral():
    field = _field(in_trunk=True)
    x = torch.rand(20, 3, dtype=torch.float64) * 2 - 1
    with torch.no_grad():
        a = field.density(x, torch.full((20,), 460.0, dtype=torch.float64))
        b = field.density(x, torch.full((20,), 640.0, dtype=torch.float64))
    assert float((a - b).abs().max()) > 1e-6
    with pytest.raises(ValueError, match="one per sample"):
        field(x, x, torch.full((20, 2), 500.0, dtype=torch.float64))


@pytest.mark.parametrize("in_trunk", [False, True])
def test_several_wavelengths_per_ray_equal_one_at_a_time(in_trunk):
    """A real spectral model, wavelengths (N, 3) at once against three (N, 1) calls: the
    trunk-conditioned model traces (ray, wavelength) pairs, the other shares the samples."""
    torch.manual_seed(0)
    model = _model("s2l2", spectral_trunk=in_trunk).eval()
    origins, d, frames, nm = _rays(64)
    with torch.no_grad():
        out, _ = model(origins, d, frames, wavelengths=nm)
        for j in range(3):
            one, _ = model(origins, d, frames, wavelengths=nm[:, j : j + 1])
            torch.testing.assert_close(out[:, j], one[:, 0], rtol=1e-9, atol=1e-12)


def test_wavelength_range_units_and_inputs_are_checked():
    model = _model("s2l2")
    assert model.wavelength_range_nm == (450.0, 650.0)
    model.check_wavelengths([450.0, 525.5, 650.0])  # in range: fine
    with pytest.raises(ValueError, match=r"700 nm is outside the trained range \[450, 650\]"):
        model.check_wavelengths([500.0, 700.0])
    with pytest.raises(ValueError, match="--extrapolate"):
        model.check_wavelengths([440.0])
    model.check_wavelengths([700.0], extrapolate=True)
    with pytest.raises(ValueError, match="mixes units.*micrometres"):
        model.check_wavelengths([500.0, 0.55], extrapolate=True)
    origins, d, frames, _ = _rays(4)
    with pytest.raises(ValueError, match=r"needs \(N, m\)"):
        model(origins, d, frames)
    plain = build_model(
        ModelConfig(width=8, depth=1, skip=None, view_width=8),
        SamplerConfig(num_samples=4, occupancy=False),
        torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]),
        3,
    ).double()
    with pytest.raises(ValueError, match="no wavelength input"):
        plain.check_wavelengths([500.0])
    with pytest.raises(ValueError, match="no wavelength input"):
        plain(origins, d, frames, wavelengths=torch.full((4, 1), 500.0))
    with pytest.raises(ValueError, match="needs the wavelengths"):
        _model("s2l2").__class__(
            ModelConfig(spectral=True), SamplerConfig(), torch.zeros(2, 3), 1, None
        )


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"model": {"spectral_trunk": True}}, "model.spectral_trunk"),
        ({"eval": {"bands_nm": [500]}}, "eval.bands_nm"),
        ({"data": {"bands_nm": [500, 0.6]}, "model": {"spectral": True}}, "mixes units"),
        ({"data": {"bands_nm": [500], "channels": ["500"]}}, "not both"),
        ({"train": {"bands_per_ray": 0}}, "train.bands_per_ray"),
    ],
)
def test_spectral_config_errors_name_the_key(values, message):
    with pytest.raises(ValueError, match=message) as info:
        config_from_dict(values, "exp.yaml")
    assert "exp.yaml" in str(info.value)
