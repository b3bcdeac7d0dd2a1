"""The NeRF trunk (positional encoding, MLP with a skip, density, view branch) and the
direction-only background field. Both emit a head's raw outputs (``num_outputs`` per sample).

Spectral fields (NeSpoF): with ``wavelength_frequencies`` set, the wavelength is an input, as
the positional encoding of (λ − 550 nm) / 100 nm (:func:`normalized_wavelength`). It enters
the view branch (and optionally the trunk, ``wavelength_in_trunk``), so one network gives the
head's outputs at any wavelength. Each sample carries ``m`` wavelengths ``(M, m)`` in nm; the
view branch is evaluated once per (sample, wavelength), the trunk once per sample when the
wavelength is not in it. Outputs then have a wavelength axis: raw ``(M, m, num_outputs)``.
The first view layer is split (features · W_f + PE(λ) · W_λ, the same as one linear layer on
their concatenation), so the features' product is computed once per sample.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from nesp_s2l2.fields.encodings import PositionalEncoding

__all__ = [
    "RadianceField",
    "BackgroundField",
    "mlp",
    "normalized_wavelength",
    "WAVELENGTH_CENTRE_NM",
    "WAVELENGTH_SCALE_NM",
]

WAVELENGTH_CENTRE_NM = 550.0
WAVELENGTH_SCALE_NM = 100.0


def normalized_wavelength(nm: torch.Tensor) -> torch.Tensor:
    """NeSpoF's network input of a wavelength: (λ − 550 nm) / 100 nm, ``(...)`` → ``(..., 1)``."""
    return ((nm - WAVELENGTH_CENTRE_NM) / WAVELENGTH_SCALE_NM).unsqueeze(-1)


class _WavelengthEncoding(nn.Module):
    """PE of the normalized wavelength: ``(...)`` nm → ``(..., out_dim)``."""

    def __init__(self, num_frequencies: int) -> None:
        super().__init__()
        self.encoding = PositionalEncoding(1, num_frequencies)
        self.out_dim = self.encoding.out_dim

    def forward(self, nm: torch.Tensor) -> torch.Tensor:
        return self.encoding(normalized_wavelength(nm.to(self.encoding.scale.dtype)))


def mlp(in_dim: int, width: int, depth: int, out_dim: int) -> nn.Sequential:
    """``depth`` ReLU layers of ``width`` then a linear layer to ``out_dim`` (depth 0: linear)."""
    layers: list[nn.Module] = []
    d = in_dim
    for _ in range(depth):
        layers += [nn.Linear(d, width), nn.ReLU(inplace=True)]
        d = width
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


class RadianceField(nn.Module):
    """NeRF-style field: density of position, head outputs of position and direction.

    Positions are normalized scene-box coordinates in [−1, 1]³; directions are unit world
    PROPAGATION directions (−camera ray direction).

    Args:
        num_outputs: raw outputs per sample (the head's ``num_outputs``).
        pos_frequencies, dir_frequencies: positional-encoding frequencies L of position and
            direction.
        width, depth: trunk hidden width and number of hidden layers (≥ 1).
        skip: index (1 … depth−1) of the trunk layer whose input is concatenated with the
            encoded position again (NeRF's skip), or None.
        view_width: hidden width of the view-dependent branch (one hidden layer).
        density_bias: added to the raw density before softplus (negative: start nearly empty).
        wavelength_frequencies: PE frequencies of the wavelength (None: no wavelength input,
            the band-as-channel field; module docstring).
        wavelength_in_trunk: the encoded wavelength also enters the trunk's first layer (the
            density then depends on it; one wavelength per sample, ``m`` = 1).
        pos_encoding: the position's encoding, a module ``(..., 3)`` → ``(..., out_dim)``
            with an ``out_dim`` (e.g. :class:`~nesp_s2l2.fields.encodings.PlaneEncoding`);
            None: the positional encoding of ``pos_frequencies``.
    """

    def __init__(
        self,
        num_outputs: int,
        pos_frequencies: int = 8,
        dir_frequencies: int = 4,
        width: int = 64,
        depth: int = 4,
        skip: int | None = 2,
        view_width: int = 64,
        density_bias: float = -1.0,
        wavelength_frequencies: int | None = None,
        wavelength_in_trunk: bool = False,
        pos_encoding: nn.Module | None = None,
    ) -> None:
        super().__init__()
        if wavelength_in_trunk and wavelength_frequencies is None:
            raise ValueError("wavelength_in_trunk: needs wavelength_frequencies (a spectral field)")
        if depth < 1 or width < 1 or view_width < 1:
            raise ValueError(
                f"width, depth, view_width: must be positive, got {width}, {depth}, {view_width}"
            )
        if skip is not None and not 1 <= skip < depth:
            raise ValueError(f"skip: must be in 1 .. depth-1 = {depth - 1} or None, got {skip}")
        self.pos_encoding = (
            PositionalEncoding(3, pos_frequencies) if pos_encoding is None else pos_encoding
        )
        self.dir_encoding = PositionalEncoding(3, dir_frequencies)
        self.skip = skip
        self.density_bias = float(density_bias)
        p = self.pos_encoding.out_dim
        self.spectral = wavelength_frequencies is not None
        self.wavelength_in_trunk = bool(wavelength_in_trunk)
        if self.spectral:
            self.wavelength_encoding = _WavelengthEncoding(int(wavelength_frequencies))
        e = self.wavelength_encoding.out_dim if self.wavelength_in_trunk else 0
        self.trunk = nn.ModuleList()
        for i in range(depth):
            d_in = p + e if i == 0 else width + (p if i == skip else 0)
            self.trunk.append(nn.Linear(d_in, width))
        # Density and feature in one matmul: output 0 is the raw density.
        self.density_feature = nn.Linear(width, 1 + width)
        self.view = nn.Sequential(
            nn.Linear(width + self.dir_encoding.out_dim, view_width),
            nn.ReLU(inplace=True),
            nn.Linear(view_width, num_outputs),
        )
        if self.spectral:  # PE(λ) · W_λ, the wavelength's share of the first view layer
            self.view_wavelength = nn.Linear(
                self.wavelength_encoding.out_dim, view_width, bias=False
            )
        self.num_outputs = num_outputs
        self.width = width
        self.depth = depth

    def _trunk(self, positions: torch.Tensor, wavelengths: torch.Tensor | None) -> torch.Tensor:
        """The last hidden trunk activation ``(..., width)``."""
        enc = self.pos_encoding(positions)
        h = enc
        if self.wavelength_in_trunk:
            if wavelengths is None:
                raise ValueError("wavelengths: this field's trunk needs them (one per sample)")
            h = torch.cat((enc, self.wavelength_encoding(wavelengths)), dim=-1)
        for i, layer in enumerate(self.trunk):
            if i == self.skip:
                h = torch.cat((h, enc), dim=-1)
            h = F.relu(layer(h), inplace=True)
        return h

    def _activate_density(self, raw: torch.Tensor) -> torch.Tensor:
        return F.softplus(raw + self.density_bias)

    def density(
        self, positions: torch.Tensor, wavelengths: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``(..., 3)`` normalized positions → ``(...)`` densities σ ≥ 0 (per world unit);
        ``wavelengths`` ``(...)`` nm only for a field with the wavelength in its trunk.
        Only the density row of the last layer is evaluated (the occupancy grid's pass)."""
        layer = self.density_feature
        raw = F.linear(self._trunk(positions, wavelengths), layer.weight[:1], layer.bias[:1])
        return self._activate_density(raw[..., 0])

    def forward(
        self,
        positions: torch.Tensor,
        directions: torch.Tensor,
        wavelengths: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(M, 3)`` positions and directions → (σ ``(M,)``, raw ``(M, num_outputs)``).

        A spectral field also takes ``wavelengths`` ``(M, m)`` in nm and returns raw
        ``(M, m, num_outputs)`` (with the wavelength in the trunk: m = 1).
        """
        if self.spectral != (wavelengths is not None):
            raise ValueError(
                "wavelengths: a spectral field needs them (M, m) in nm"
                if self.spectral
                else "wavelengths: this field has no wavelength input (model.spectral is off)"
            )
        if self.wavelength_in_trunk and wavelengths.shape[-1] != 1:
            raise ValueError(
                f"wavelengths: a field with the wavelength in its trunk takes one per sample, "
                f"got {tuple(wavelengths.shape)}"
            )
        out = self.density_feature(
            self._trunk(positions, None if wavelengths is None else wavelengths[..., 0])
        )
        sigma = self._activate_density(out[..., 0])
        h = torch.cat((out[..., 1:], self.dir_encoding(directions)), dim=-1)
        if wavelengths is None:
            return sigma, self.view(h)
        first, act, last = self.view
        h = first(h).unsqueeze(-2) + self.view_wavelength(self.wavelength_encoding(wavelengths))
        return sigma, last(act(h))

    def encoding_parameters(self) -> list[nn.Parameter]:
        """The learned position encoding's parameters (a :class:`PlaneEncoding`'s planes;
        none for the positional encoding): the optimizer gives them their own learning rate."""
        return list(self.pos_encoding.parameters())

    def flops_per_sample(self) -> int:
        """Multiply-adds ×2 of one forward pass of one sample (linear layers only; a plane
        encoding's lookups are not counted)."""
        return 2 * sum(
            m.in_features * m.out_features for m in self.modules() if isinstance(m, nn.Linear)
        )


class BackgroundField(nn.Module):
    """Radiance arriving from outside the scene box, a function of direction only.

    Args:
        num_outputs: raw outputs (the head's ``num_outputs``).
        dir_frequencies: positional-encoding frequencies of the direction.
        width, depth: hidden width and layers.
        wavelength_frequencies: PE frequencies of the wavelength, an input next to the
            direction (None: none; module docstring).
    """

    def __init__(
        self,
        num_outputs: int,
        dir_frequencies: int = 4,
        width: int = 64,
        depth: int = 2,
        wavelength_frequencies: int | None = None,
    ) -> None:
        super().__init__()
        self.dir_encoding = PositionalEncoding(3, dir_frequencies)
        self.spectral = wavelength_frequencies is not None
        extra = 0
        if self.spectral:
            self.wavelength_encoding = _WavelengthEncoding(int(wavelength_frequencies))
            extra = self.wavelength_encoding.out_dim
        self.net = mlp(self.dir_encoding.out_dim + extra, width, depth, num_outputs)
        self.num_outputs = num_outputs

    def forward(
        self, directions: torch.Tensor, wavelengths: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``(N, 3)`` unit propagation directions → raw ``(N, num_outputs)``; a spectral field
        takes ``wavelengths`` ``(N, m)`` nm and returns ``(N, m, num_outputs)``."""
        if self.spectral != (wavelengths is not None):
            raise ValueError(
                "wavelengths: a spectral background field needs them (N, m) in nm"
                if self.spectral
                else "wavelengths: this background field has no wavelength input"
            )
        enc = self.dir_encoding(directions)
        if wavelengths is None:
            return self.net(enc)
        lam = self.wavelength_encoding(wavelengths)  # (N, m, E)
        enc = enc.unsqueeze(-2).expand(*lam.shape[:-1], enc.shape[-1])
        return self.net(torch.cat((enc, lam), dim=-1))
