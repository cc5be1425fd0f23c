"""Exponential moving average of a module's parameters, with the usual warm-up."""
import copy

import torch
from torch import nn


class EMA(nn.Module):
    """``decay_t = min(decay, (1 + t) / (10 + t))``; buffers are copied, not averaged."""

    def __init__(self, model: nn.Module, decay: float = 0.999):
        super().__init__()
        if not 0.0 <= decay < 1.0:
            raise ValueError(f"EMA decay must be in [0, 1), got {decay}")
        self.decay = decay
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.register_buffer("num_updates", torch.zeros((), dtype=torch.long))

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        t = int(self.num_updates)
        decay = min(self.decay, (1 + t) / (10 + t))
        for ema_p, p in zip(self.model.parameters(), model.parameters()):
            ema_p.lerp_(p.detach(), 1 - decay)
        for ema_b, b in zip(self.model.buffers(), model.buffers()):
            ema_b.copy_(b)
        self.num_updates += 1
