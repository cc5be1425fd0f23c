"""VDD's Gaussian mixture on the teacher's frozen trunk: the same K LoRA experts and router as CoRDE.

Component z's mean is LoRA expert z's one-call plan: the x0 its denoiser predicts from a fixed noise
chunk eps_z at the level ``start`` of the schedule (the level CoRDE's fresh plans start from), so
with B = 0 the K means are the teacher's one-step plans from K different noises (distinct from the
first step, on the teacher's manifold). Stds are one learnt diagonal per component (softplus + a
floor), not a function of the state: the trunk gives the means, a std network would be a second
backbone. The gate is CoRDE's router network on the normalised history (log-softmax).
"""
import torch
from torch import nn
from torch.nn import functional as F

from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.nets.router import RouterNet


class TrunkVDDNet(nn.Module):
    def __init__(self, trunk: nn.Module, schedule, *, prediction_type: str, obs_dim: int, n_obs_steps: int,
                 horizon: int, action_dim: int, n_experts: int = 8, rank: int = 3, alpha: float = 8.0,
                 lora_mlp: bool = False, gate_hidden: int = 128, min_std: float = 1e-3, init_std: float = 0.3,
                 start: float = 0.8):
        super().__init__()
        if min_std <= 0 or init_std <= min_std:
            raise ValueError(f"need 0 < min_std < init_std, got min_std={min_std}, init_std={init_std}")
        if not 0.0 < start <= 1.0:
            raise ValueError(f"start must be in (0, 1], got {start}")
        self.hparams = dict(obs_dim=obs_dim, n_obs_steps=n_obs_steps, horizon=horizon, action_dim=action_dim,
                            n_experts=n_experts, rank=rank, alpha=alpha, lora_mlp=lora_mlp, gate_hidden=gate_hidden,
                            min_std=min_std, init_std=init_std, start=start)
        self.n_experts, self.horizon, self.action_dim, self.min_std = n_experts, horizon, action_dim, min_std
        self.schedule, self.prediction_type = schedule, prediction_type
        self.experts = LoRAExperts(trunk, n_experts=n_experts, rank=rank, alpha=alpha, lora_mlp=lora_mlp)
        self.start_step = schedule.step_at(start)
        ab = schedule.alpha_bar(torch.tensor(self.start_step))
        # the zero chunk noised to the start level, one fixed noise per component (saved with the weights)
        self.register_buffer("start_chunk", (1 - ab).sqrt() * torch.randn(n_experts, horizon, action_dim))
        self.std_param = nn.Parameter(torch.full((n_experts, horizon, action_dim),
                                                 float(torch.log(torch.expm1(torch.tensor(init_std - min_std))))))
        self.gate = RouterNet(obs_dim=obs_dim, n_obs_steps=n_obs_steps, n_experts=n_experts, hidden=gate_hidden)

    def _x0(self, out: torch.Tensor, x_t: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        return self.schedule.split_prediction(out, x_t, t, self.prediction_type)[0]

    def means(self, obs_norm: torch.Tensor) -> torch.Tensor:
        """[B, n, O] -> every expert's one-call plan from its own start chunk, [B, K, H, A]."""
        b, k = obs_norm.shape[0], self.n_experts
        x_t = self.start_chunk.unsqueeze(1).expand(k, b, self.horizon, self.action_dim)
        t = torch.full((k, b), self.start_step, device=obs_norm.device, dtype=torch.long)
        obs = obs_norm.unsqueeze(0).expand(k, *obs_norm.shape)
        with self.experts.routing(None):
            out = self.experts.trunk(x_t, obs, t)  # [K, B, H, A]: expert z on its own chunk
        return self._x0(out, x_t, t).movedim(0, 1)

    def component_mean(self, obs_norm: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        """Component ``index[b]``'s mean for each row, [B, H, A]: one routed trunk pass, not K."""
        x_t = self.start_chunk[index]
        t = torch.full(index.shape, self.start_step, device=obs_norm.device, dtype=torch.long)
        out = self.experts.forward_routed(x_t, obs_norm, t, index[:, None])[:, 0]
        return self._x0(out, x_t, t)

    def log_gate(self, obs_norm: torch.Tensor) -> torch.Tensor:
        return torch.log_softmax(self.gate(obs_norm), -1)

    def forward(self, obs_norm: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Normalised history [B, n, O] -> means [B, K, H, A], stds [B, K, H, A], log gate [B, K]."""
        mean = self.means(obs_norm)
        std = (F.softplus(self.std_param) + self.min_std).expand_as(mean)
        return mean, std, self.log_gate(obs_norm)

    def gate_parameters(self):
        return self.gate.parameters()

    def expert_parameters(self):
        return [*self.experts.lora_parameters(), self.std_param]
