"""AutoCGP-style concept encoder (after Zhou et al., ICLR 2025), small and state-based.

A transformer encodes the observation history into a key; the key is matched against a
codebook of C unit concept vectors, ``p(c|o) = softmax(cos(key, code_c) / tau)``. Training
(``AutoCGPLoss``): the soft code must predict the demonstrated action chunk and the state
``goal_offset`` steps ahead (a sub-goal), and reconstruct the current state; a balancing
term keeps every concept in use while each assignment stays confident. The codebook follows
the keys assigned to it by an EMA (no gradient).
"""
import torch
import torch.nn.functional as F
from torch import nn

from corde_rl.concepts.history import HistoryTransformer
from corde_rl.utils.registry import register_kind


@register_kind("autocgp")
class AutoCGPEncoder(HistoryTransformer):
    def __init__(self, *, obs_dim: int, n_obs_steps: int, n_concepts: int = 8, d_model: int = 64,
                 n_layers: int = 2, n_heads: int = 4, tau: float = 0.1, codebook_decay: float = 0.99,
                 blind_tail: int = 0):
        super().__init__(obs_dim=obs_dim, n_obs_steps=n_obs_steps, n_concepts=n_concepts, tau=tau, d_model=d_model,
                         n_layers=n_layers, n_heads=n_heads, blind_tail=blind_tail)
        self.hparams = dict(obs_dim=obs_dim, n_obs_steps=n_obs_steps, n_concepts=n_concepts, d_model=d_model,
                            n_layers=n_layers, n_heads=n_heads, tau=tau, codebook_decay=codebook_decay,
                            blind_tail=blind_tail)
        self.codebook_decay = codebook_decay
        self.key = nn.Linear(d_model, d_model)
        self.register_buffer("codebook", F.normalize(torch.randn(n_concepts, d_model), dim=-1))

    def keys(self, observation: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.key(self.features(observation)), dim=-1)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """Raw history [B, n, O] -> p(c|o) [B, C]."""
        return torch.softmax(self.keys(observation) @ self.codebook.T / self.tau, dim=-1)

    @torch.no_grad()
    def update_codebook(self, keys: torch.Tensor, probs: torch.Tensor) -> None:
        mass = probs.sum(0, keepdim=True).T  # [C, 1]
        centre = probs.T @ keys / mass.clamp_min(1e-6)
        used = mass.squeeze(-1) > 1e-3
        mixed = self.codebook_decay * self.codebook + (1 - self.codebook_decay) * centre
        self.codebook[used] = F.normalize(mixed[used], dim=-1)


class AutoCGPLoss(nn.Module):
    """Action prediction + sub-goal prediction + state reconstruction from the soft code, + balance."""

    def __init__(self, encoder: AutoCGPEncoder, *, action_dim: int, horizon: int, obs_dim: int,
                 balance_weight: float = 1.0, hidden: int = 128):
        super().__init__()
        self.encoder = encoder
        d = encoder.codebook.shape[1]
        head = lambda out: nn.Sequential(nn.Linear(d + obs_dim, hidden), nn.Mish(), nn.Linear(hidden, out))  # noqa: E731
        self.action_head, self.goal_head = head(horizon * action_dim), head(obs_dim)
        self.recon_head = nn.Sequential(nn.Linear(d, hidden), nn.Mish(), nn.Linear(hidden, encoder.seen_dim))
        self.balance_weight = balance_weight

    def forward(self, observation, action_norm, goal) -> dict:
        enc = self.encoder
        keys = enc.keys(observation)
        codebook = enc.codebook.clone()  # the EMA update below must not touch this graph
        probs = torch.softmax(keys @ codebook.T / enc.tau, dim=-1)
        code = probs @ codebook
        state = enc.normalize(observation[:, -1])
        ctx = torch.cat([code, state], -1)
        losses = {
            "action": F.mse_loss(self.action_head(ctx), action_norm.flatten(1)),
            "goal": F.mse_loss(self.goal_head(ctx), enc.normalize(goal)),
            "recon": F.mse_loss(self.recon_head(code), state[:, :enc.seen_dim]),  # not the task id it cannot see
        }
        usage = probs.mean(0)
        # balanced usage (high entropy of the mean) with confident samples (low mean entropy)
        entropy_of_mean = -(usage * usage.clamp_min(1e-12).log()).sum()
        mean_entropy = -(probs * probs.clamp_min(1e-12).log()).sum(-1).mean()
        losses["balance"] = self.balance_weight * (mean_entropy - entropy_of_mean)
        if self.training:
            enc.update_codebook(keys.detach(), probs.detach())
        return losses
