"""CoRDEEnergyLoss: the M-step losses of the distributional (energy) distillation.

loss_expert = E[ sum_z q*(z) ES_z ]   ES_z: expert z's energy score against the teacher's plans for the row
loss_router = E[ KL(q* || q_psi) ]
The responsibility-weighted score matching of ``CoRDELoss`` with the squared epsilon error replaced by a strictly
proper scoring rule on whole one-call plans: each expert learns the teacher's plan distribution for an input, not
its mean, so a one-call student can keep the diversity the teacher's stochastic (SDE) sampler gives its plans.
"""
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch
from torchrl.objectives import LossModule

from corde_rl.objectives.corde import router_kl


class CoRDEEnergyLoss(LossModule):
    """responsibility, expert_energy, router_logits (each [B, K]) -> loss_expert, loss_router (scalars)."""

    @dataclass
    class _AcceptedKeys:
        responsibility: str = "responsibility"
        expert_energy: str = "expert_energy"
        router_logits: str = "router_logits"

    default_keys = _AcceptedKeys
    out_keys = ["loss_expert", "loss_router"]

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    @property
    def in_keys(self):
        return [self.tensor_keys.responsibility, self.tensor_keys.expert_energy, self.tensor_keys.router_logits]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        q = tensordict.get(self.tensor_keys.responsibility).detach()
        score = tensordict.get(self.tensor_keys.expert_energy)
        if score.shape != q.shape:
            raise ValueError(f"'{self.tensor_keys.expert_energy}' has shape {list(score.shape)}, expected [B, K] = "
                             f"{list(q.shape)}")
        log_router = torch.log_softmax(tensordict.get(self.tensor_keys.router_logits), -1)
        return TensorDict({"loss_expert": (q * score).sum(-1).mean(), "loss_router": router_kl(q, log_router)},
                          batch_size=[])
