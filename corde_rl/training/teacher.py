"""Training loop for a diffusion-policy teacher on a demonstration replay buffer."""
import math

import torch
from tqdm.auto import tqdm

from corde_rl.objectives.diffusion import DiffusionLoss
from corde_rl.policies.diffusion import DiffusionPolicy
from corde_rl.utils.ema import EMA
from corde_rl.utils.logging import log_metrics


def cosine_with_warmup(optimizer, warmup: int, total: int):
    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        return 0.5 * (1 + math.cos(math.pi * min(1.0, (step - warmup) / max(1, total - warmup))))
    return torch.optim.lr_scheduler.LambdaLR(optimizer, factor)


def train_diffusion_policy(policy: DiffusionPolicy, buffer, *, steps: int, lr: float = 1e-3,
                           weight_decay: float = 1e-4, warmup: int = 200, ema_decay: float = 0.999,
                           grad_clip: float = 1.0, logger=None, log_every: int = 100,
                           device="cpu", progress: bool = True) -> DiffusionPolicy:
    """Trains ``policy`` in place and returns its EMA copy (the one to evaluate and save)."""
    loss_module = DiffusionLoss(policy).to(device)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=lr, weight_decay=weight_decay)
    scheduler = cosine_with_warmup(optimizer, warmup, steps)
    ema = EMA(policy, ema_decay)

    def update(batch):
        loss = loss_module(batch)
        optimizer.zero_grad(set_to_none=True)
        loss["loss_diffusion"].backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(policy.parameters(), grad_clip)
        optimizer.step()
        scheduler.step()
        ema.update(policy)
        return loss.detach().set("grad_norm", grad_norm.detach())

    bar = tqdm(range(steps), desc="teacher", disable=not progress, mininterval=2.0)
    running = None
    for step in bar:
        out = update(buffer.sample().to(device))
        value = out["loss_diffusion"].item()
        running = value if running is None else 0.98 * running + 0.02 * value
        if step % log_every == 0 or step == steps - 1:
            bar.set_postfix(loss=f"{running:.4f}")
            if logger is not None:
                log_metrics(logger, {"train/loss_diffusion": value, "train/grad_norm": out["grad_norm"].item(),
                                     "train/lr": scheduler.get_last_lr()[0]}, step)
    return ema.model
