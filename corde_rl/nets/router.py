"""Router q_psi(z|o): an MLP on the flattened observation history -> K logits."""
import torch
from torch import nn


class RouterNet(nn.Module):
    def __init__(self, *, obs_dim: int, n_obs_steps: int, n_experts: int, hidden: int = 128, n_layers: int = 2):
        super().__init__()
        if n_experts < 1:
            raise ValueError(f"n_experts (K) must be >= 1, got {n_experts}")
        self.hparams = dict(obs_dim=obs_dim, n_obs_steps=n_obs_steps, n_experts=n_experts, hidden=hidden,
                            n_layers=n_layers)
        layers, width = [], obs_dim * n_obs_steps
        for _ in range(n_layers):
            layers += [nn.Linear(width, hidden), nn.Mish()]
            width = hidden
        layers.append(nn.Linear(width, n_experts))
        self.net = nn.Sequential(*layers)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.net(observation.flatten(-2))
