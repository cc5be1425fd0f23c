"""Reverse-process samplers with the number of function evaluations (NFE) as a setting.

``ancestral`` is DDPM's stochastic sampler (a discretised reverse SDE; eta = 1), ``ddim``
the deterministic probability-flow sampler (ODE; eta = 0). Both visit ``nfe`` timesteps
spaced "trailing" (the first call is always at the last training step).
"""
from typing import Callable

import torch

from corde_rl.diffusion.schedule import NoiseSchedule

SAMPLERS = {"ancestral": 1.0, "ddim": 0.0}


def sampling_timesteps(num_steps: int, nfe: int, start: int | None = None) -> list[int]:
    """``nfe`` steps from ``start`` (default: the last training step) down to 0, trailing spacing."""
    top = num_steps if start is None else start + 1
    if not 1 <= top <= num_steps:
        raise ValueError(f"the start step must be in [0, {num_steps - 1}], got {start}")
    if not 1 <= nfe <= top:
        raise ValueError(f"nfe must be in [1, {top}] when starting at step {top - 1} of a {num_steps}-step "
                         f"schedule, got {nfe}")
    return [int(round(top - i * top / nfe)) - 1 for i in range(nfe)]


@torch.no_grad()
def sample(model: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], schedule: NoiseSchedule, *,
           shape: tuple[int, ...], nfe: int, sampler: str = "ancestral", prediction_type: str = "epsilon",
           clip: float | None = 1.0, generator: torch.Generator | None = None,
           device: torch.device | str = "cpu", x_init: torch.Tensor | None = None,
           t_start: int | None = None, noise: torch.Tensor | None = None) -> torch.Tensor:
    """Draws x0 of ``shape``; ``model(x_t, t)`` returns the prediction for a batch of t [shape[0]].

    With ``x_init`` and ``t_start`` the chain starts from ``x_init`` noised to step ``t_start``
    (SDEdit-style warm start) instead of pure noise, and the NFE steps span [t_start, 0].
    ``noise`` (standard normal, ``shape``) replaces the chain's first draw (later ancestral draws stay random).
    """
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler '{sampler}', expected one of {sorted(SAMPLERS)}")
    if (x_init is None) != (t_start is None):
        raise ValueError("x_init and t_start must be given together")
    eta = SAMPLERS[sampler]
    steps = sampling_timesteps(schedule.num_steps, nfe, t_start)
    if noise is None:
        x = torch.randn(shape, generator=generator, device=device)
    elif tuple(noise.shape) != tuple(shape):
        raise ValueError(f"noise has shape {list(noise.shape)}, expected {list(shape)}")
    else:
        x = noise.to(device)
    if x_init is not None:
        x = schedule.add_noise(x_init, x, torch.full(shape[:1], t_start, device=device, dtype=torch.long))
    for i, t_now in enumerate(steps):
        t_prev = steps[i + 1] if i + 1 < len(steps) else -1
        t = torch.full(shape[:1], t_now, device=device, dtype=torch.long)
        x0, eps = schedule.split_prediction(model(x, t), x, t, prediction_type)
        if clip is not None:
            x0 = x0.clamp(-clip, clip)
            ab_t = schedule.alpha_bar(t).reshape(-1, *([1] * (x.dim() - 1)))
            eps = (x - ab_t.sqrt() * x0) / (1 - ab_t).clamp_min(1e-12).sqrt()
        x = ddim_step(schedule, x0, eps=eps, t_now=t_now, t_prev=t_prev, eta=eta, generator=generator)
    return x


def ddim_step(schedule: NoiseSchedule, x0: torch.Tensor, *, eps: torch.Tensor, t_now: int, t_prev: int,
              eta: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """One generalised DDIM step from t_now to t_prev (t_prev = -1: the clean sample)."""
    ab_t = schedule.alpha_bar(torch.tensor(t_now)).to(x0)
    ab_prev = schedule.alpha_bar(torch.tensor(t_prev)).to(x0)
    sigma = eta * ((1 - ab_prev) / (1 - ab_t) * (1 - ab_t / ab_prev)).clamp_min(0).sqrt()
    direction = (1 - ab_prev - sigma ** 2).clamp_min(0).sqrt() * eps
    x = ab_prev.sqrt() * x0 + direction
    if t_prev >= 0 and eta > 0:
        x = x + sigma * torch.randn(x0.shape, generator=generator, device=x0.device)
    return x


@torch.no_grad()
def ode_endpoint(model: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], schedule: NoiseSchedule, *,
                 x_t: torch.Tensor, t: torch.Tensor, n_steps: int, prediction_type: str = "epsilon",
                 clip: float | None = 1.0) -> torch.Tensor:
    """Deterministic DDIM (eta = 0) from each row's own step ``t`` [B] down to the clean sample.

    Row b visits ``n_steps`` steps evenly spaced on [t_b, 0] (repeated steps where t_b + 1 < n_steps
    are no-ops); returns x0 [B, ...], the teacher's probability-flow endpoint from ``x_t``.
    """
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    view = (-1, *([1] * (x_t.dim() - 1)))
    top = (t.long() + 1).to(torch.float64)
    x = x_t
    for i in range(n_steps):
        t_now = (torch.round(top - i * top / n_steps) - 1).long()
        t_prev = (torch.round(top - (i + 1) * top / n_steps) - 1).long()
        x0, eps = schedule.split_prediction(model(x, t_now), x, t_now, prediction_type)
        ab_now = schedule.alpha_bar(t_now).reshape(view)
        if clip is not None:
            x0 = x0.clamp(-clip, clip)
            eps = (x - ab_now.sqrt() * x0) / (1 - ab_now).clamp_min(1e-12).sqrt()
        ab_prev = schedule.alpha_bar(t_prev).reshape(view)
        x = torch.where((t_prev < t_now).reshape(view), ab_prev.sqrt() * x0 + (1 - ab_prev).sqrt() * eps, x)
    return x


def consistent_eps(schedule: NoiseSchedule, x_t: torch.Tensor, t: torch.Tensor, x0: torch.Tensor) -> torch.Tensor:
    """The epsilon whose single DDIM jump from (x_t, t) lands exactly on ``x0``."""
    ab = schedule.alpha_bar(t).reshape(-1, *([1] * (x_t.dim() - 1)))
    return (x_t - ab.sqrt() * x0) / (1 - ab).clamp_min(1e-12).sqrt()
