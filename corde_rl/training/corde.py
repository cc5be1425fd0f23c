"""The CoRDE distillation objective on the training loop: E-step in the pipeline, M-steps for experts
and router, the P_CE M-step as a hook after each optimiser step."""
import torch

from corde_rl.metrics.routing import routing_diagnostics
from corde_rl.training.loop import CheckpointSpec, OptimSpec, TrainingLoop


def train_corde(pipeline, loss_module, *, policy, buffer, steps: int, lr_experts: float = 1e-3,
                lr_router: float = 1e-3, cosine_lr: bool = True, hooks=(), logger=None, log_every: int = 100,
                device="cpu", progress: bool = True, frozen_experts: int = 0,
                checkpoint: CheckpointSpec | None = None) -> dict:
    """Trains ``policy``'s LoRA experts and router in place; returns the last diagnostics.

    Each step: a batch through ``pipeline`` (E-step), ``loss_module`` (M-steps 1-2: expert and
    router losses, disjoint parameters), one Adam step, then every ``hook(td, step)`` (M-step 3:
    ``corde_rl.modules.MappingUpdate`` updates P_CE). ``cosine_lr``: both learning rates decay
    to 0 along a cosine over ``steps``. ``frozen_experts``: experts 0..n-1 get no update (incremental
    experts: only the new ones and the router learn). ``checkpoint``: periodic training state, resume.
    """
    if not 0 <= frozen_experts < policy.experts.n_experts:
        raise ValueError(f"frozen_experts must be in [0, K={policy.experts.n_experts}), got {frozen_experts}")
    handles = [p.register_hook(lambda g: torch.cat([torch.zeros_like(g[:frozen_experts]), g[frozen_experts:]]))
               for p in policy.experts.lora_parameters()] if frozen_experts else []
    groups = [{"params": list(policy.experts.lora_parameters()), "lr": lr_experts},
              {"params": list(policy.router.parameters()), "lr": lr_router}]
    loop = TrainingLoop("corde", steps=steps, modules={"policy": policy},
                        optimizers={"main": OptimSpec(groups, lr=lr_experts,
                                                      schedule="cosine" if cosine_lr else "constant")},
                        hooks=hooks, logger=logger, log_every=log_every, checkpoint=checkpoint, progress=progress)

    diagnostics = {}

    def update(step: int):
        td = pipeline(buffer.sample().to(device))
        losses = loss_module(td)
        loop.step("main", losses["loss_expert"] + losses["loss_router"])
        scalars = {"loss_expert": losses["loss_expert"].detach(), "loss_router": losses["loss_router"].detach()}
        if loop.is_log_step(step):
            diagnostics.clear()
            diagnostics.update(routing_diagnostics(td["router_probs"].detach(), td["responsibility"].detach()))
            diagnostics.update({k: float(v) for k, v in scalars.items()})
            scalars |= diagnostics
        return scalars, td

    try:
        loop.run(update)
    finally:
        for handle in handles:
            handle.remove()
    return diagnostics
