"""Min-max normaliser to [-1, 1], fitted on data, statistics held as module buffers."""
import torch
from torch import nn


class Normalizer(nn.Module):
    """Maps each feature of the last dimension from [low, high] to [-1, 1].

    Features whose range is narrower than ``eps`` are centred but not scaled.
    """

    def __init__(self, dim: int, eps: float = 1e-4):
        super().__init__()
        self.eps = eps
        self.register_buffer("low", -torch.ones(dim))
        self.register_buffer("high", torch.ones(dim))

    @classmethod
    def fit(cls, data: torch.Tensor, eps: float = 1e-4) -> "Normalizer":
        flat = data.reshape(-1, data.shape[-1]).float()
        if not torch.isfinite(flat).all():
            raise ValueError("cannot fit a normaliser on data with NaN or inf entries")
        norm = cls(flat.shape[-1], eps)
        norm.low.copy_(flat.min(0).values)
        norm.high.copy_(flat.max(0).values)
        return norm

    def loc_scale(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(centre, half-range) of the buffers, recomputed only when they change (in place, moved or replaced)."""
        low, high = self.low, self.high
        key = (low.data_ptr(), high.data_ptr(), low._version, high._version, self.eps)
        if self.__dict__.get("_loc_scale_key") != key:
            half = (high - low) / 2
            self.__dict__["_loc_scale"] = (high + low) / 2, torch.where(half < self.eps / 2, torch.ones_like(half), half)
            self.__dict__["_loc_scale_key"] = key
        return self.__dict__["_loc_scale"]

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        loc, scale = self.loc_scale()
        return (x - loc) / scale

    def unnormalize(self, x: torch.Tensor) -> torch.Tensor:
        loc, scale = self.loc_scale()
        return x * scale + loc

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.normalize(x)
