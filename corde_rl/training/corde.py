"""The CoRDE distillation loop: E-step in the pipeline, M-steps for experts and router, hooks after."""
import torch
from tqdm.auto import tqdm

from corde_rl.metrics.routing import routing_diagnostics
from corde_rl.utils.logging import log_metrics


def train_corde(pipeline, loss_module, *, policy, buffer, steps: int, lr_experts: float = 1e-3,
                lr_router: float = 1e-3, cosine_lr: bool = True, hooks=(), logger=None, log_every: int = 100,
                device="cpu", progress: bool = True, frozen_experts: int = 0) -> dict:
    """Trains ``policy``'s LoRA experts and router in place; returns the last diagnostics.

    Each step: a batch through ``pipeline`` (E-step), ``loss_module`` (M-steps 1-2: expert and
    router losses, disjoint parameters), one Adam step, then every ``hook(td, step)`` (M-step 3:
    ``corde_rl.modules.MappingUpdate`` updates P_CE). ``cosine_lr``: both learning rates decay
    to 0 along a cosine over ``steps``. ``frozen_experts``: experts 0..n-1 get no update (incremental
    experts: only the new ones and the router learn).
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    if not 0 <= frozen_experts < policy.experts.n_experts:
        raise ValueError(f"frozen_experts must be in [0, K={policy.experts.n_experts}), got {frozen_experts}")
    handles = [p.register_hook(lambda g: torch.cat([torch.zeros_like(g[:frozen_experts]), g[frozen_experts:]]))
               for p in policy.experts.lora_parameters()] if frozen_experts else []
    optimizer = torch.optim.Adam([{"params": list(policy.experts.lora_parameters()), "lr": lr_experts},
                                  {"params": list(policy.router.parameters()), "lr": lr_router}])
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, steps) if cosine_lr else None
    diagnostics = {}
    bar = tqdm(range(steps), desc="corde", disable=not progress, mininterval=2.0)
    try:
        for step in bar:
            td = pipeline(buffer.sample().to(device))
            losses = loss_module(td)
            optimizer.zero_grad(set_to_none=True)
            (losses["loss_expert"] + losses["loss_router"]).backward()
            optimizer.step()
            if scheduler is not None:
                scheduler.step()
            for hook in hooks:
                hook(td, step)
            if step % log_every == 0 or step == steps - 1:
                diagnostics = routing_diagnostics(td["router_probs"].detach(), td["responsibility"].detach()) | {
                    "loss_expert": losses["loss_expert"].item(), "loss_router": losses["loss_router"].item()}
                bar.set_postfix(expert=f"{diagnostics['loss_expert']:.4f}", ppl=f"{diagnostics['ppl']:.2f}")
                if logger is not None:
                    log_metrics(logger, {f"train/{k}": v for k, v in diagnostics.items()}, step)
    finally:
        for handle in handles:
            handle.remove()
    return diagnostics
