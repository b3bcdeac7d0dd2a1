"""Encodings of a position or direction: the sin/cos positional encoding (NeRF, one ``sin``
call per batch) and multi-resolution factorized planes (K-Planes' space planes), a learned
encoding (its measurements, and why it needs K-Planes' regularizers on an unbounded scene:
docs/real_capture.md)."""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["PositionalEncoding", "PlaneEncoding", "ENCODINGS"]

ENCODINGS = ("positional", "planes")  # model.encoding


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


class PlaneEncoding(nn.Module):
    """Multi-resolution factorized planes (K-Planes, Fridovich-Keil et al. 2023, its three
    space planes; TensoRF's plane factors): at each resolution r, three planes of C learned
    features on r × r nodes spanning [−1, 1]², over the coordinate pairs (x, y), (x, z),
    (y, z). A point's feature at a level is the product of its three bilinear lookups
    (``F.grid_sample``, nodes at the corners: ``align_corners=True``); the levels are
    concatenated after the point itself.

    Args:
        resolutions: nodes per side of each level's planes (each ≥ 2), coarse to fine.
        features: C, features per plane and level.
        init_range: the features start uniform in this range (K-Planes': (0.1, 0.5)), so the
            products start away from 0 and every plane gets a gradient.

    ``forward``: ``(..., 3)`` points in [−1, 1]³ (outside: clamped to the border) →
    ``(..., out_dim)``, ``out_dim = 3 + C·len(resolutions)``: [x, level 0, level 1, …].
    """

    def __init__(
        self,
        resolutions: tuple[int, ...] | list[int] = (64, 128, 256, 512),
        features: int = 4,
        init_range: tuple[float, float] = (0.1, 0.5),
    ) -> None:
        super().__init__()
        resolutions = [int(r) for r in resolutions]
        if not resolutions or min(resolutions) < 2:
            raise ValueError(f"resolutions: need one or more, each >= 2, got {resolutions}")
        if features < 1:
            raise ValueError(f"features: must be positive, got {features}")
        self.resolutions = resolutions
        self.features = int(features)
        lo, hi = init_range
        # planes[l] (3, C, r, r): batch index = plane (xy, xz, yz), grid_sample's (x, y) = the
        # pair's (first, second) coordinate
        self.planes = nn.ParameterList(
            nn.Parameter(torch.empty(3, self.features, r, r).uniform_(lo, hi)) for r in resolutions
        )

    @property
    def out_dim(self) -> int:
        return 3 + self.features * len(self.resolutions)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] != 3:
            raise ValueError(f"x: expected (..., 3), got {tuple(x.shape)}")
        lead = x.shape[:-1]
        flat = x.reshape(-1, 3).to(self.planes[0].dtype)
        pairs = torch.stack((flat[:, [0, 1]], flat[:, [0, 2]], flat[:, [1, 2]])).unsqueeze(2)
        out = [flat]
        for plane in self.planes:
            # (3, C, N, 1): the three lookups; their product is the level's feature (N, C)
            looked = F.grid_sample(
                plane, pairs, mode="bilinear", padding_mode="border", align_corners=True
            )
            out.append(looked.squeeze(-1).prod(0).t())
        return torch.cat(out, dim=-1).reshape(*lead, self.out_dim)

    def total_variation(self) -> torch.Tensor:
        """K-Planes' total variation of the planes (scalar), as nerfstudio's ``space_tv_loss``
        (``nerfstudio/models/kplanes.py``): each plane's mean squared difference of
        neighbouring nodes along its first axis plus that along its second, averaged over the
        three planes and the levels. 0 for constant planes; it penalizes features that change
        from node to node, the texture a field memorizes single rays with."""
        total = self.planes[0].new_zeros(())
        for plane in self.planes:  # (3, C, r, r): the three planes' means are alike in size
            across = (plane[..., 1:, :] - plane[..., :-1, :]).pow(2).mean(dim=(1, 2, 3))
            along = (plane[..., 1:] - plane[..., :-1]).pow(2).mean(dim=(1, 2, 3))
            total = total + (across + along).sum()
        return total / (3 * len(self.planes))

    def extra_repr(self) -> str:
        return f"resolutions={self.resolutions}, features={self.features}"
