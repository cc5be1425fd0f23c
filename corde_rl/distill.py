"""The CoRDE distillation loop: E-step in the pipeline, M-steps for experts, router and P_CE."""
import torch
from tqdm.auto import tqdm

from corde_rl.corde.mapping import all_reduce_counts, soft_counts
from corde_rl.metrics.routing import routing_diagnostics
from corde_rl.utils.logging import log_metrics


def train_corde(pipeline, loss_module, prior, experts, router, buffer, steps: int, lr_experts: float = 1e-3,
                lr_router: float = 1e-3, mapping_alpha: float = 0.1, mapping_eta: float = 0.05,
                mapping_warmup: int = 0, logger=None, log_every: int = 100, device="cpu",
                progress: bool = True, cosine_lr: bool = True) -> dict:
    """Trains the LoRA experts, the router and P_CE in place; returns the last diagnostics.

    P_CE stays at its initial value for the first ``mapping_warmup`` steps, so that the experts
    first specialise under it; updated from the start, uniform evidence flattens it to uniform.
    ``cosine_lr``: both learning rates decay to 0 along a cosine over ``steps``.
    """
    optimizer = torch.optim.Adam([{"params": list(experts.lora_parameters()), "lr": lr_experts},
                                  {"params": list(router.parameters()), "lr": lr_router}])
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, max(steps, 1)) if cosine_lr else None
    diagnostics = {}
    bar = tqdm(range(steps), desc="corde", disable=not progress, mininterval=2.0)
    for step in bar:
        td = pipeline(buffer.sample().to(device))
        losses = loss_module(td)
        optimizer.zero_grad(set_to_none=True)
        (losses["loss_expert"] + losses["loss_router"]).backward()  # disjoint parameters
        optimizer.step()
        if scheduler is not None:
            scheduler.step()
        counts = all_reduce_counts(soft_counts(td["concept_probs"], td["responsibility"].detach()))
        if step >= mapping_warmup:
            prior.update_mapping(counts, mapping_alpha, mapping_eta)
        if step % log_every == 0 or step == steps - 1:
            diagnostics = routing_diagnostics(td["router_probs"].detach(), td["responsibility"].detach()) | {
                "loss_expert": losses["loss_expert"].item(), "loss_router": losses["loss_router"].item()}
            bar.set_postfix(expert=f"{diagnostics['loss_expert']:.4f}", ppl=f"{diagnostics['ppl']:.2f}")
            if logger is not None:
                log_metrics(logger, {f"train/{k}": v for k, v in diagnostics.items()}, step)
    return diagnostics
