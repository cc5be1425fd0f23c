"""Denoiser trunks: (noisy action chunk [*, H, A], observation history [*, n_obs, O], t [*]) -> [*, H, A].

Every operation broadcasts over the leading dims, so K experts can be run as one extra
leading dimension (the LoRA ensemble relies on this).
"""
import torch
from torch import nn

from corde_rl.nets.attention import DecoderBlock
from corde_rl.nets.embeddings import SinusoidalEmbedding


class DiffusionTransformer(nn.Module):
    """Action-chunk tokens attend to condition tokens [timestep, obs_1..obs_n] (Diffusion Policy style)."""

    def __init__(self, *, action_dim: int, obs_dim: int, horizon: int, n_obs_steps: int,
                 d_model: int = 64, n_layers: int = 2, n_heads: int = 4, mlp_mult: int = 4):
        super().__init__()
        for name, value in dict(action_dim=action_dim, obs_dim=obs_dim, horizon=horizon,
                                n_obs_steps=n_obs_steps, d_model=d_model, n_layers=n_layers).items():
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        self.action_in = nn.Linear(action_dim, d_model)
        self.obs_in = nn.Linear(obs_dim, d_model)
        self.action_pos = nn.Parameter(torch.randn(horizon, d_model) * 0.02)
        self.cond_pos = nn.Parameter(torch.randn(n_obs_steps + 1, d_model) * 0.02)
        self.time_emb = nn.Sequential(SinusoidalEmbedding(d_model), nn.Linear(d_model, 4 * d_model),
                                      nn.Mish(), nn.Linear(4 * d_model, d_model))
        self.cond_mlp = nn.Sequential(nn.Linear(d_model, 4 * d_model), nn.Mish(), nn.Linear(4 * d_model, d_model))
        self.blocks = nn.ModuleList(DecoderBlock(d_model, n_heads, mlp_mult) for _ in range(n_layers))
        self.norm_out = nn.LayerNorm(d_model)
        self.head = nn.Linear(d_model, action_dim)

    def forward(self, noisy_action: torch.Tensor, observation: torch.Tensor, timestep: torch.Tensor) -> torch.Tensor:
        x = self.action_in(noisy_action) + self.action_pos
        obs_tokens = self.obs_in(observation)
        time_token = self.time_emb(timestep).unsqueeze(-2).expand(*obs_tokens.shape[:-2], 1, -1)
        cond = torch.cat([time_token, obs_tokens], dim=-2) + self.cond_pos
        cond = self.cond_mlp(cond)
        for block in self.blocks:
            x = block(x, cond)
        return self.head(self.norm_out(x))


class MLPDenoiser(nn.Module):
    """Residual MLP on [flattened chunk, flattened history, timestep embedding]."""

    def __init__(self, *, action_dim: int, obs_dim: int, horizon: int, n_obs_steps: int,
                 hidden: int = 256, n_layers: int = 4):
        super().__init__()
        self.horizon, self.action_dim = horizon, action_dim
        self.time_emb = SinusoidalEmbedding(64)
        self.inp = nn.Linear(horizon * action_dim + n_obs_steps * obs_dim + 64, hidden)
        self.layers = nn.ModuleList(nn.Sequential(nn.LayerNorm(hidden), nn.Linear(hidden, hidden), nn.Mish())
                                    for _ in range(n_layers))
        self.head = nn.Linear(hidden, horizon * action_dim)

    def forward(self, noisy_action: torch.Tensor, observation: torch.Tensor, timestep: torch.Tensor) -> torch.Tensor:
        h = torch.cat([noisy_action.flatten(-2), observation.flatten(-2), self.time_emb(timestep)], dim=-1)
        h = self.inp(h)
        for layer in self.layers:
            h = h + layer(h)
        return self.head(h).unflatten(-1, (self.horizon, self.action_dim))


DENOISERS = {"transformer": DiffusionTransformer, "mlp": MLPDenoiser}


def make_denoiser(kind: str, **kwargs) -> nn.Module:
    if kind not in DENOISERS:
        raise ValueError(f"unknown denoiser kind '{kind}', expected one of {sorted(DENOISERS)}")
    return DENOISERS[kind](**kwargs)
