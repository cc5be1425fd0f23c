"""VDDLoss: the variational distillation objectives of VDD's Gaussian-mixture student.

Gate (soft cross-entropy to responsibilities on demonstration actions):
    q(z|a,s) ∝ N(a | mu_z(s), Sigma_z(s)) q(z|s)   (detached),   loss_gate = -E[ sum_z q(z|a,s) log q(z|s) ]
Experts (reparameterised samples a = mu_z + sigma_z xi, ``n_samples`` per state and component):
    loss_expert = -E_s[ sum_z q(z|s) ( E_xi[ score_T(a) . a + log q~(z|a,s) ] + H(N_z) ) ]
with q(z|s) detached, q~ the responsibilities under the detached mixture (the gradient reaches
them through a only), and the teacher's score at a small noise level t taken on the clean sample
placed on that level's scale: score_T(a) = -sqrt(ab_t / (1 - ab_t)) eps_T(sqrt(ab_t) a, s, t),
the score of the data smoothed by the level's noise. The entropy sits inside the q(z|s) weight
(the per-state ELBO), so a component the gate never uses is not inflated for nothing.
"""
import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch
from torchrl.objectives import LossModule

from corde_rl.diffusion.samplers import consistent_eps
from corde_rl.utils.distributed import randint_rows, randn_rows


def gaussian_log_prob(x: torch.Tensor, mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """Diagonal Gaussian log-density summed over the last dimension."""
    return (-0.5 * ((x - mean) / std).pow(2) - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1)


def vdd_responsibilities(action: torch.Tensor, mean: torch.Tensor, std: torch.Tensor,
                         log_gate: torch.Tensor) -> torch.Tensor:
    """q(z|a,s) [B, K] for actions [B, D] under components [B, K, D] and the gate's log q(z|s) [B, K]."""
    return torch.softmax(gaussian_log_prob(action.unsqueeze(1), mean, std) + log_gate, -1)


class VDDLoss(LossModule):
    @dataclass
    class _AcceptedKeys:
        obs_norm: str = "obs_norm"
        action_norm: str = "action_norm"
        mean: str = "vdd_mean"
        std: str = "vdd_std"
        log_gate: str = "vdd_log_gate"

    default_keys = _AcceptedKeys
    out_keys = ["loss_expert", "loss_gate"]

    def __init__(self, teacher, t_range: tuple[int, int] = (1, 9), n_samples: int = 2):
        super().__init__()
        steps = teacher.schedule.num_steps
        low, high = t_range
        if not 0 <= low < high <= steps:
            raise ValueError(f"t_range must satisfy 0 <= low < high <= {steps}, got {tuple(t_range)}")
        if n_samples < 1:
            raise ValueError(f"n_samples must be >= 1, got {n_samples}")
        self.teacher, self.low, self.high, self.n_samples = teacher, low, high, n_samples

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    @property
    def in_keys(self):
        k = self.tensor_keys
        return [k.obs_norm, k.action_norm, k.mean, k.std, k.log_gate]

    @torch.no_grad()
    def teacher_score(self, action: torch.Tensor, obs_norm: torch.Tensor) -> torch.Tensor:
        """score_T at clean samples [N, H, A] (one random small level each)."""
        t = randint_rows(self.low, self.high, n=action.shape[0], device=action.device)
        ab = self.teacher.schedule.alpha_bar(t).reshape(-1, 1, 1)
        x_t = ab.sqrt() * action
        out = self.teacher.denoiser(x_t, obs_norm, t)
        eps = out if self.teacher.prediction_type == "epsilon" else consistent_eps(self.teacher.schedule, x_t, t, out)
        return -(ab / (1 - ab)).sqrt() * eps

    def expert_loss(self, obs_norm, mean, std, log_gate) -> torch.Tensor:
        b, k = mean.shape[:2]
        s = self.n_samples
        xi = randn_rows((b, k, s, *mean.shape[2:]), device=mean.device, dtype=mean.dtype)
        action = mean.unsqueeze(2) + std.unsqueeze(2) * xi  # [B, K, S, H, A]
        obs = obs_norm.unsqueeze(1).expand(b, k * s, *obs_norm.shape[1:]).reshape(b * k * s, *obs_norm.shape[1:])
        score = self.teacher_score(action.detach().reshape(b * k * s, *mean.shape[2:]), obs).reshape(action.shape)
        score_term = (score * action).flatten(3).sum(-1)  # [B, K, S]
        flat = action.flatten(3)  # [B, K, S, D]
        # log N(a_{z,s} | component z') for every z' under the detached mixture: [B, K, S, K']
        log_joint = gaussian_log_prob(flat.unsqueeze(3), mean.detach().flatten(2)[:, None, None],
                                      std.detach().flatten(2)[:, None, None]) + log_gate.detach()[:, None, None]
        log_resp = torch.log_softmax(log_joint, -1).diagonal(dim1=1, dim2=3).permute(0, 2, 1)  # [B, K, S]
        entropy = (std.log().flatten(2).sum(-1) + 0.5 * flat.shape[-1] * math.log(2 * math.pi * math.e))
        weight = log_gate.detach().exp()
        return -(weight * ((score_term + log_resp).mean(-1) + entropy)).sum(-1).mean()

    def gate_loss(self, action_norm, mean, std, log_gate) -> torch.Tensor:
        target = vdd_responsibilities(action_norm.flatten(1), mean.detach().flatten(2), std.detach().flatten(2),
                                      log_gate.detach())
        return -(target * log_gate).sum(-1).mean()

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        k = self.tensor_keys
        obs, action = tensordict.get(k.obs_norm), tensordict.get(k.action_norm)
        mean, std, log_gate = tensordict.get(k.mean), tensordict.get(k.std), tensordict.get(k.log_gate)
        return TensorDict({"loss_expert": self.expert_loss(obs, mean, std, log_gate),
                           "loss_gate": self.gate_loss(action, mean, std, log_gate)}, batch_size=[])
