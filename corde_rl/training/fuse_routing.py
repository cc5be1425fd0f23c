"""Fused routing: one small net distilled from CoRDE's exact routing rule, so that a one-call plan routes at
the cost of a few matrix products instead of the concept encoder's transformer, P_CE and the router.

After distillation, on the demonstrations' observation windows, a ``RouterNet`` (started from the router's
weights) learns h~ = h_psi(o) + beta log(p(c|o) P_CE) by KL(softmax(h~) || softmax(f(o))). It approximates
the rule: its top-1 agreement with the rule is measured on windows drawn apart from the training batches.
"""
import copy
import math

import torch
import torch.nn.functional as F

from tqdm.auto import tqdm

FUSION_RECORD = "fused_routing.json"  # the report of fuse_routing in a CoRDE artefact's directory


def _windows(buffer, device) -> torch.Tensor:
    return buffer.sample().get("observation").to(device)


@torch.no_grad()
def routing_agreement(policy, observation: torch.Tensor) -> dict:
    """{agreement: share of rows whose fused top-1 is the exact rule's, kl: mean KL(exact || fused)}."""
    obs_norm = policy.teacher.obs_normalizer.normalize(observation)
    exact = policy.selection_logits(observation, obs_norm)
    fused = policy.fused_router(obs_norm)
    kl = F.kl_div(fused.log_softmax(-1), exact.log_softmax(-1), log_target=True, reduction="batchmean")
    return {"agreement": (exact.argmax(-1) == fused.argmax(-1)).float().mean().item(), "kl": kl.item()}


def fuse_routing(policy, buffer, *, steps: int, lr: float = 1e-3, eval_batches: int = 16,
                 progress: bool = False) -> dict:
    """Sets ``policy.fused_router`` (trained ``steps`` steps on ``buffer``'s windows, cosine LR) and returns
    {fuse_steps, fuse_agreement, fuse_kl} on ``eval_batches`` batches drawn before training."""
    if steps < 1:
        raise ValueError(f"fuse_routing needs steps >= 1, got {steps}")
    device = next(policy.parameters()).device
    was_training = policy.training
    policy.eval()
    held_out = torch.cat([_windows(buffer, device) for _ in range(eval_batches)])
    fused = copy.deepcopy(policy.router_net).train().requires_grad_(True)
    policy.fused_router = fused
    optimizer = torch.optim.Adam(fused.parameters(), lr=lr)
    normalize = policy.teacher.obs_normalizer.normalize
    for step in tqdm(range(steps), desc="fusing the router", mininterval=2.0, disable=not progress):
        observation = _windows(buffer, device)
        with torch.no_grad():
            obs_norm = normalize(observation)
            target = policy.selection_logits(observation, obs_norm).log_softmax(-1)
        loss = F.kl_div(fused(obs_norm).log_softmax(-1), target, log_target=True, reduction="batchmean")
        for group in optimizer.param_groups:
            group["lr"] = lr * 0.5 * (1 + math.cos(math.pi * step / steps))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    fused.eval().requires_grad_(False)
    policy.train(was_training)
    report = routing_agreement(policy, held_out)
    return {"fuse_steps": steps, "fuse_agreement": report["agreement"], "fuse_kl": report["kl"]}
