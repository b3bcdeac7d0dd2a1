"""Sin/cos positional encoding (NeRF), computed with one ``sin`` call per batch."""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = ["PositionalEncoding"]


class PositionalEncoding(nn.Module):
    """γ(x) = [x, sin(2^k x), cos(2^k x)]_{k=0..L-1} for each input coordinate.

    Args:
        in_dim: number of input coordinates D (3 for positions and directions).
        num_frequencies: L (0 gives the identity, or an empty encoding without the input).
        include_input: prepend x itself.

    ``forward``: ``(..., D)`` → ``(..., out_dim)``, ``out_dim = D·(include_input + 2L)``.
    The layout is [x, sin(f_0 x), …, sin(f_{L−1} x), cos(f_0 x), …] (coordinates fastest).
    Positions are expected in about [−1, 1] (the sampler normalizes by the scene box).
    """

    def __init__(self, in_dim: int, num_frequencies: int, include_input: bool = True) -> None:
        super().__init__()
        if in_dim < 1:
            raise ValueError(f"in_dim: must be positive, got {in_dim}")
        if num_frequencies < 0:
            raise ValueError(f"num_frequencies: must be >= 0, got {num_frequencies}")
        self.in_dim = in_dim
        self.num_frequencies = num_frequencies
        self.include_input = include_input
        freqs = 2.0 ** torch.arange(num_frequencies, dtype=torch.float32)
        # One sin call: cos(u) = sin(u + π/2).
        scale = torch.cat((freqs, freqs)).repeat_interleave(in_dim)  # (2L·D,)
        shift = torch.cat(
            (torch.zeros(num_frequencies * in_dim), torch.full((num_frequencies * in_dim,), 0.5))
        )
        self.register_buffer("scale", scale, persistent=False)
        self.register_buffer("shift", shift * math.pi, persistent=False)

    @property
    def out_dim(self) -> int:
        return self.in_dim * (int(self.include_input) + 2 * self.num_frequencies)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] != self.in_dim:
            raise ValueError(f"x: expected (..., {self.in_dim}), got {tuple(x.shape)}")
        if self.num_frequencies == 0:
            return x if self.include_input else x[..., :0]
        reps = 2 * self.num_frequencies
        tiled = x.repeat(*([1] * (x.dim() - 1)), reps)  # (..., 2L·D), coordinates fastest
        enc = torch.sin(torch.addcmul(self.shift, tiled, self.scale))
        return torch.cat((x, enc), dim=-1) if self.include_input else enc

    def extra_repr(self) -> str:
        return (
            f"in_dim={self.in_dim}, num_frequencies={self.num_frequencies}, "
            f"include_input={self.include_input}"
        )
