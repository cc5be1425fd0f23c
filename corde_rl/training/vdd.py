"""VDD's training loop: per iteration ``expert_steps`` expert updates, then one gate update."""
import torch
from tensordict.nn import TensorDictSequential
from tqdm.auto import tqdm

from corde_rl.metrics.routing import routing_diagnostics
from corde_rl.modules.diffusion_steps import PolicyInputs
from corde_rl.objectives.vdd import VDDLoss, vdd_responsibilities
from corde_rl.policies.vdd import VDDHead, VDDPolicy
from corde_rl.utils.logging import log_metrics


def vdd_pipeline(teacher, policy: VDDPolicy) -> TensorDictSequential:
    """observation, action -> obs_norm, action_norm (the teacher's normalisers) -> the mixture's outputs."""
    return TensorDictSequential(PolicyInputs(teacher), VDDHead(policy.net))


def vdd_diagnostics(td) -> dict:
    """Routing figures comparable with CoRDE's: the gate as router, q(z|a,s) as the posterior."""
    responsibility = vdd_responsibilities(td["action_norm"].flatten(1), td["vdd_mean"].flatten(2),
                                          td["vdd_std"].flatten(2), td["vdd_log_gate"])
    return routing_diagnostics(td["vdd_log_gate"].exp(), responsibility)


def train_vdd(policy: VDDPolicy, teacher, *, buffer, steps: int, lr: float = 1e-3, lr_gate: float = 1e-3,
              expert_steps: int = 2, t_range=(1, 9), n_samples: int = 2, cosine_lr: bool = True, logger=None,
              log_every: int = 100, device="cpu", progress: bool = True) -> dict:
    """Trains ``policy.net`` in place for ``steps`` iterations; returns the last diagnostics."""
    pipeline = vdd_pipeline(teacher, policy)
    loss = VDDLoss(teacher, tuple(t_range), n_samples)
    expert_opt = torch.optim.Adam(policy.net.expert_parameters(), lr=lr)
    gate_opt = torch.optim.Adam(policy.net.gate_parameters(), lr=lr_gate)
    schedulers = [torch.optim.lr_scheduler.CosineAnnealingLR(o, max(steps, 1)) for o in (expert_opt, gate_opt)]
    diagnostics = {}
    bar = tqdm(range(steps), desc="vdd", disable=not progress, mininterval=2.0)
    for step in bar:
        for _ in range(expert_steps):
            td = pipeline(buffer.sample().to(device))
            loss_expert = loss.expert_loss(td["obs_norm"], td["vdd_mean"], td["vdd_std"], td["vdd_log_gate"])
            expert_opt.zero_grad(set_to_none=True)
            loss_expert.backward()
            expert_opt.step()
        td = pipeline(buffer.sample().to(device))
        loss_gate = loss.gate_loss(td["action_norm"], td["vdd_mean"], td["vdd_std"], td["vdd_log_gate"])
        gate_opt.zero_grad(set_to_none=True)
        loss_gate.backward()
        gate_opt.step()
        for scheduler in schedulers if cosine_lr else ():
            scheduler.step()
        if step % log_every == 0 or step == steps - 1:
            with torch.no_grad():
                diagnostics = vdd_diagnostics(td) | {"loss_expert": loss_expert.item(), "loss_gate": loss_gate.item()}
            bar.set_postfix(expert=f"{diagnostics['loss_expert']:.3g}", ppl=f"{diagnostics['ppl']:.2f}")
            if logger is not None:
                log_metrics(logger, {f"train/{k}": v for k, v in diagnostics.items()}, step)
    return diagnostics
