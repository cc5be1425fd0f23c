"""DDPM noise schedule and forward noising."""
import math

import torch
from torch import nn

PREDICTION_TYPES = ("epsilon", "sample")


class NoiseSchedule(nn.Module):
    """Discrete-time schedule over ``num_steps`` steps (``cosine``: squared-cosine, capped; ``linear``)."""

    def __init__(self, num_steps: int = 100, kind: str = "cosine", beta_max: float = 0.999):
        super().__init__()
        if num_steps < 1:
            raise ValueError(f"num_steps must be >= 1, got {num_steps}")
        if kind == "cosine":
            f = lambda s: math.cos((s + 0.008) / 1.008 * math.pi / 2) ** 2  # noqa: E731
            betas = torch.tensor([min(1 - f((i + 1) / num_steps) / f(i / num_steps), beta_max)
                                  for i in range(num_steps)], dtype=torch.float64)
        elif kind == "linear":
            betas = torch.linspace(1e-4, 0.02, num_steps, dtype=torch.float64) * (1000 / num_steps)
        else:
            raise ValueError(f"unknown schedule kind '{kind}', expected 'cosine' or 'linear'")
        self.num_steps = num_steps
        self.register_buffer("alphas_cumprod", torch.cumprod(1 - betas, 0).float())

    def alpha_bar(self, t: torch.Tensor) -> torch.Tensor:
        """alpha-bar at integer steps t; t = -1 gives 1 (clean data)."""
        padded = torch.cat([self.alphas_cumprod.new_ones(1), self.alphas_cumprod])
        return padded[t.long() + 1]

    def step_at(self, fraction: float) -> int:
        """The step a chain started at ``fraction`` in (0, 1] of the schedule begins from."""
        return max(0, min(self.num_steps - 1, int(round(fraction * self.num_steps)) - 1))

    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        ab = self.alpha_bar(t).reshape(*t.shape, *([1] * (x0.dim() - t.dim())))
        return ab.sqrt() * x0 + (1 - ab).sqrt() * noise

    def sample_timesteps(self, shape, device=None, generator=None) -> torch.Tensor:
        return torch.randint(self.num_steps, shape, device=device, generator=generator)

    def split_prediction(self, model_out: torch.Tensor, x_t: torch.Tensor, t: torch.Tensor,
                         prediction_type: str) -> tuple[torch.Tensor, torch.Tensor]:
        """(x0, eps) implied by a model output of the given type."""
        ab = self.alpha_bar(t).reshape(*t.shape, *([1] * (x_t.dim() - t.dim())))
        if prediction_type == "epsilon":
            return (x_t - (1 - ab).sqrt() * model_out) / ab.sqrt(), model_out
        if prediction_type == "sample":
            return model_out, (x_t - ab.sqrt() * model_out) / (1 - ab).clamp_min(1e-12).sqrt()
        raise ValueError(f"unknown prediction_type '{prediction_type}', expected one of {PREDICTION_TYPES}")
