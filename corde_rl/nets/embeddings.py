import math

import torch
from torch import nn


class SinusoidalEmbedding(nn.Module):
    """Diffusion timestep [*] -> [*, dim] sinusoidal features."""

    def __init__(self, dim: int, max_period: float = 10_000.0):
        super().__init__()
        half = dim // 2
        self.register_buffer("freqs", torch.exp(-math.log(max_period) * torch.arange(half) / half), persistent=False)

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        args = t.float()[..., None] * self.freqs
        return torch.cat([args.sin(), args.cos()], dim=-1)
