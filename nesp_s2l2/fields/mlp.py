"""The NeRF trunk (positional encoding, MLP with a skip, density, view branch) and the
direction-only background field. Both emit a head's raw outputs (``num_outputs`` per sample).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from nesp_s2l2.fields.encodings import PositionalEncoding

__all__ = ["RadianceField", "BackgroundField", "mlp"]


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
    ) -> None:
        super().__init__()
        if depth < 1 or width < 1 or view_width < 1:
            raise ValueError(
                f"width, depth, view_width: must be positive, got {width}, {depth}, {view_width}"
            )
        if skip is not None and not 1 <= skip < depth:
            raise ValueError(f"skip: must be in 1 .. depth-1 = {depth - 1} or None, got {skip}")
        self.pos_encoding = PositionalEncoding(3, pos_frequencies)
        self.dir_encoding = PositionalEncoding(3, dir_frequencies)
        self.skip = skip
        self.density_bias = float(density_bias)
        p = self.pos_encoding.out_dim
        self.trunk = nn.ModuleList()
        for i in range(depth):
            d_in = p if i == 0 else width + (p if i == skip else 0)
            self.trunk.append(nn.Linear(d_in, width))
        # Density and feature in one matmul: output 0 is the raw density.
        self.density_feature = nn.Linear(width, 1 + width)
        self.view = nn.Sequential(
            nn.Linear(width + self.dir_encoding.out_dim, view_width),
            nn.ReLU(inplace=True),
            nn.Linear(view_width, num_outputs),
        )
        self.num_outputs = num_outputs
        self.width = width
        self.depth = depth

    def _trunk(self, positions: torch.Tensor) -> torch.Tensor:
        enc = self.pos_encoding(positions)
        h = enc
        for i, layer in enumerate(self.trunk):
            if i == self.skip:
                h = torch.cat((h, enc), dim=-1)
            h = F.relu(layer(h), inplace=True)
        return self.density_feature(h)

    def _activate_density(self, raw: torch.Tensor) -> torch.Tensor:
        return F.softplus(raw + self.density_bias)

    def density(self, positions: torch.Tensor) -> torch.Tensor:
        """``(..., 3)`` normalized positions → ``(...)`` densities σ ≥ 0 (per world unit)."""
        return self._activate_density(self._trunk(positions)[..., 0])

    def forward(
        self, positions: torch.Tensor, directions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(..., 3)`` positions and directions → (σ ``(...)``, raw ``(..., num_outputs)``)."""
        out = self._trunk(positions)
        sigma = self._activate_density(out[..., 0])
        h = torch.cat((out[..., 1:], self.dir_encoding(directions)), dim=-1)
        return sigma, self.view(h)

    def flops_per_sample(self) -> int:
        """Multiply-adds ×2 of one forward pass of one sample (linear layers only)."""
        return 2 * sum(
            m.in_features * m.out_features for m in self.modules() if isinstance(m, nn.Linear)
        )


class BackgroundField(nn.Module):
    """Radiance arriving from outside the scene box, a function of direction only.

    Args:
        num_outputs: raw outputs (the head's ``num_outputs``).
        dir_frequencies: positional-encoding frequencies of the direction.
        width, depth: hidden width and layers.
    """

    def __init__(
        self, num_outputs: int, dir_frequencies: int = 4, width: int = 64, depth: int = 2
    ) -> None:
        super().__init__()
        self.dir_encoding = PositionalEncoding(3, dir_frequencies)
        self.net = mlp(self.dir_encoding.out_dim, width, depth, num_outputs)
        self.num_outputs = num_outputs

    def forward(self, directions: torch.Tensor) -> torch.Tensor:
        """``(..., 3)`` unit propagation directions → raw ``(..., num_outputs)``."""
        return self.net(self.dir_encoding(directions))
