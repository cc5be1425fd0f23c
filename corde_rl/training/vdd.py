"""VDD's objective on the training loop: per iteration ``expert_steps`` expert updates, then one gate update."""
import torch
from tensordict.nn import TensorDictSequential

from corde_rl.metrics.routing import routing_diagnostics
from corde_rl.modules.diffusion_steps import PolicyInputs
from corde_rl.objectives.vdd import VDDLoss, vdd_responsibilities
from corde_rl.policies.vdd import VDDHead, VDDPolicy
from corde_rl.training.loop import CheckpointSpec, OptimSpec, TrainingLoop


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
              log_every: int = 100, device="cpu", progress: bool = True,
              checkpoint: CheckpointSpec | None = None) -> dict:
    """Trains ``policy.net`` in place for ``steps`` iterations; returns the last diagnostics."""
    pipeline = vdd_pipeline(teacher, policy)
    loss = VDDLoss(teacher, tuple(t_range), n_samples)
    schedule = "cosine" if cosine_lr else "constant"
    loop = TrainingLoop("vdd", steps=steps, modules={"net": policy.net},
                        optimizers={"expert": OptimSpec(policy.net.expert_parameters(), lr=lr, schedule=schedule),
                                    "gate": OptimSpec(policy.net.gate_parameters(), lr=lr_gate, schedule=schedule)},
                        logger=logger, log_every=log_every, checkpoint=checkpoint, progress=progress)
    diagnostics = {}

    def update(step: int) -> dict:
        for _ in range(expert_steps):
            td = pipeline(buffer.sample().to(device))
            loss_expert = loss.expert_loss(td["obs_norm"], td["vdd_mean"], td["vdd_std"], td["vdd_log_gate"])
            loop.step("expert", loss_expert)
        td = pipeline(buffer.sample().to(device))
        loss_gate = loss.gate_loss(td["action_norm"], td["vdd_mean"], td["vdd_std"], td["vdd_log_gate"])
        loop.step("gate", loss_gate)
        scalars = {"loss_expert": loss_expert.detach(), "loss_gate": loss_gate.detach()}
        if loop.is_log_step(step):
            with torch.no_grad():
                diagnostics.clear()
                diagnostics.update(vdd_diagnostics(td) | {k: float(v) for k, v in scalars.items()})
            scalars |= {k: v for k, v in diagnostics.items() if not isinstance(v, list)}
        return scalars

    loop.run(update)
    return diagnostics
