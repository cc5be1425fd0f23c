"""VDD's student (Zhou et al., 2024): a Gaussian mixture of K experts over action chunks.

A transformer backbone on the (normalised) observation history feeds one head for all K component
means, one for their diagonal standard deviations (softplus + a floor) and a residual-MLP gate on
the detached features (log-softmax). Every parameter is trained (a full-parameter student); the
means' output biases start random, so the K components differ from the first step.
"""
import torch
from torch import nn
from torch.nn import functional as F

from corde_rl.nets.history import ObservationTransformer


class ResidualGate(nn.Module):
    def __init__(self, d_in: int, n_experts: int, hidden: int = 128, n_blocks: int = 2):
        super().__init__()
        self.inp = nn.Linear(d_in, hidden)
        self.blocks = nn.ModuleList(nn.Sequential(nn.LayerNorm(hidden), nn.Linear(hidden, hidden), nn.Mish(),
                                                  nn.Linear(hidden, hidden)) for _ in range(n_blocks))
        self.out = nn.Linear(hidden, n_experts)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        h = self.inp(features)
        for block in self.blocks:
            h = h + block(h)
        return torch.log_softmax(self.out(h), -1)


class VDDNet(nn.Module):
    def __init__(self, *, obs_dim: int, n_obs_steps: int, horizon: int, action_dim: int, n_experts: int = 8,
                 d_model: int = 64, n_layers: int = 2, n_heads: int = 4, gate_hidden: int = 128,
                 min_std: float = 1e-3, init_std: float = 0.3, init_bias_std: float = 0.5):
        super().__init__()
        if n_experts < 1:
            raise ValueError(f"n_experts (K) must be >= 1, got {n_experts}")
        if min_std <= 0 or init_std <= min_std:
            raise ValueError(f"need 0 < min_std < init_std, got min_std={min_std}, init_std={init_std}")
        self.hparams = dict(obs_dim=obs_dim, n_obs_steps=n_obs_steps, horizon=horizon, action_dim=action_dim,
                            n_experts=n_experts, d_model=d_model, n_layers=n_layers, n_heads=n_heads,
                            gate_hidden=gate_hidden, min_std=min_std, init_std=init_std, init_bias_std=init_bias_std)
        self.n_experts, self.horizon, self.action_dim, self.min_std = n_experts, horizon, action_dim, min_std
        self.backbone = ObservationTransformer(obs_dim=obs_dim, n_obs_steps=n_obs_steps, d_model=d_model,
                                               n_layers=n_layers, n_heads=n_heads)
        width = n_experts * horizon * action_dim
        self.mean_head = nn.Linear(d_model, width)
        self.std_head = nn.Linear(d_model, width)
        self.gate = ResidualGate(d_model, n_experts, gate_hidden)
        with torch.no_grad():
            self.mean_head.bias.normal_(0.0, init_bias_std)
            self.std_head.weight.mul_(0.1)
            # softplus(b) + min_std = init_std
            self.std_head.bias.fill_(float(torch.log(torch.expm1(torch.tensor(init_std - min_std)))))

    def forward(self, obs_norm: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Normalised history [B, n, O] -> means [B, K, H, A], stds [B, K, H, A], log gate [B, K]."""
        features = self.backbone.encode(obs_norm)
        shape = (features.shape[0], self.n_experts, self.horizon, self.action_dim)
        mean = self.mean_head(features).reshape(shape)
        std = F.softplus(self.std_head(features)).reshape(shape) + self.min_std
        return mean, std, self.gate(features.detach())

    def log_gate(self, obs_norm: torch.Tensor) -> torch.Tensor:
        return self.gate(self.backbone.encode(obs_norm))

    def component_mean(self, obs_norm: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        """Component ``index[b]``'s mean for each row, [B, H, A] (one backbone pass computes them all)."""
        mean = self(obs_norm)[0]
        return mean[torch.arange(len(index), device=mean.device), index]

    def gate_parameters(self):
        return self.gate.parameters()

    def expert_parameters(self):
        gate = {id(p) for p in self.gate.parameters()}
        return [p for p in self.parameters() if id(p) not in gate]
