"""CoRDELoss: the M-step losses for the experts and the router.

loss_expert = E[ sum_z q*(z) ||eps_T - eps_z||^2 ]   (+ data_weight * E[ sum_z q*(z) ||eps - eps_z||^2 ])
loss_router = E[ KL(q* || q_psi) ]
q* is detached in both; the expert term never reaches the router (its inputs are the expert
and teacher predictions only) and the router term never reaches the experts.

``weighting="truncated_snr"`` (with the noise schedule) weighs each sample's epsilon error by
max(1, 1 / SNR_t) = max(1, (1 - ab_t) / ab_t), i.e. its clean-sample error truncated at SNR 1
(the weighting of Salimans & Ho's progressive distillation): at high noise, where a one-step
student's output x0 = (x_t - sqrt(1 - ab) eps) / sqrt(ab) amplifies epsilon errors, the loss
counts them as x0 errors instead of letting the low-noise samples dominate.

``router_target="score"`` is the ablation "router without responsibility supervision": the router
learns end to end through the score loss of its own mixture, ||eps_T - sum_z q_psi(z) eps_z||^2
(experts detached there, so the expert term is unchanged), instead of by KL to q*.
"""
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch
from torchrl.objectives import LossModule


def router_kl(responsibility: torch.Tensor, log_router: torch.Tensor) -> torch.Tensor:
    """E[ KL(q* || q_psi) ] over the batch (q* [B, K] detached by the caller, log q_psi [B, K])."""
    return (torch.special.xlogy(responsibility, responsibility) - responsibility * log_router).sum(-1).mean()


class CoRDELoss(LossModule):
    """Examples:
        >>> td = TensorDict({"responsibility": torch.full((4, 3), 1 / 3), "expert_eps": torch.randn(4, 3, 8, 2),
        ...                  "teacher_eps": torch.randn(4, 8, 2), "router_logits": torch.zeros(4, 3)}, [4])
        >>> sorted(CoRDELoss()(td).keys())
        ['loss_expert', 'loss_router']
    """

    @dataclass
    class _AcceptedKeys:
        responsibility: str = "responsibility"
        expert_eps: str = "expert_eps"
        teacher_eps: str = "teacher_eps"
        router_logits: str = "router_logits"
        noise: str = "noise"
        timestep: str = "timestep"

    default_keys = _AcceptedKeys
    out_keys = ["loss_expert", "loss_router"]

    WEIGHTINGS = ("uniform", "truncated_snr")
    ROUTER_TARGETS = ("responsibility", "score")

    def __init__(self, data_weight: float = 0.0, weighting: str = "uniform", schedule=None,
                 router_target: str = "responsibility"):
        super().__init__()
        if data_weight < 0:
            raise ValueError(f"data_weight must be >= 0, got {data_weight}")
        if weighting not in self.WEIGHTINGS:
            raise ValueError(f"weighting must be one of {self.WEIGHTINGS}, got '{weighting}'")
        if weighting != "uniform" and schedule is None:
            raise ValueError(f"weighting='{weighting}' needs the noise schedule")
        if router_target not in self.ROUTER_TARGETS:
            raise ValueError(f"router_target must be one of {self.ROUTER_TARGETS}, got '{router_target}'")
        self.data_weight, self.weighting, self.schedule = data_weight, weighting, schedule
        self.router_target = router_target

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    @property
    def in_keys(self):
        keys = [self.tensor_keys.responsibility, self.tensor_keys.expert_eps, self.tensor_keys.teacher_eps,
                self.tensor_keys.router_logits]
        keys += [self.tensor_keys.noise] if self.data_weight else []
        return keys + ([self.tensor_keys.timestep] if self.weighting != "uniform" else [])

    def sample_weight(self, tensordict: TensorDictBase) -> torch.Tensor | float:
        if self.weighting == "uniform":
            return 1.0
        ab = self.schedule.alpha_bar(tensordict.get(self.tensor_keys.timestep))
        return ((1 - ab) / ab).clamp_min(1.0)

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        q = tensordict.get(self.tensor_keys.responsibility).detach()
        expert_eps = tensordict.get(self.tensor_keys.expert_eps)
        teacher_eps = tensordict.get(self.tensor_keys.teacher_eps).detach()
        if expert_eps.shape[:2] != q.shape:
            raise ValueError(f"'{self.tensor_keys.expert_eps}' has shape {list(expert_eps.shape)}, "
                             f"expected [B, K, ...] with [B, K] = {list(q.shape)}")
        weight = self.sample_weight(tensordict)
        per_expert = (expert_eps - teacher_eps.unsqueeze(1)).pow(2).flatten(2).mean(-1)
        loss_expert = (weight * (q * per_expert).sum(-1)).mean()
        if self.data_weight:
            noise = tensordict.get(self.tensor_keys.noise).detach()
            data = (expert_eps - noise.unsqueeze(1)).pow(2).flatten(2).mean(-1)
            loss_expert = loss_expert + self.data_weight * (weight * (q * data).sum(-1)).mean()
        log_router = torch.log_softmax(tensordict.get(self.tensor_keys.router_logits), -1)
        if self.router_target == "responsibility":
            loss_router = router_kl(q, log_router)
        else:
            shape = log_router.shape + (1,) * (expert_eps.dim() - 2)
            mixture = (log_router.exp().reshape(shape) * expert_eps.detach()).sum(1)
            loss_router = (weight * (mixture - teacher_eps).pow(2).flatten(1).mean(-1)).mean()
        return TensorDict({"loss_expert": loss_expert, "loss_router": loss_router}, batch_size=[])
