"""The shared body of the learnt concept encoders: a non-causal transformer over the history."""
import torch
from torch import nn


class HistoryTransformer(nn.Module):
    """Raw history [B, n, O] -> min-max normalised -> transformer -> the latest step's feature [B, d].

    Subclasses turn the feature into ``p(c|o)`` over ``n_concepts`` with temperature ``tau``.
    """

    def __init__(self, obs_dim: int, n_obs_steps: int, n_concepts: int, tau: float, d_model: int = 64,
                 n_layers: int = 2, n_heads: int = 4):
        if n_concepts < 2:
            raise ValueError(f"n_concepts must be >= 2, got {n_concepts}")
        super().__init__()
        self.n_concepts, self.tau = n_concepts, tau
        self.obs_in = nn.Linear(obs_dim, d_model)
        self.pos = nn.Parameter(torch.randn(n_obs_steps, d_model) * 0.02)
        layer = nn.TransformerEncoderLayer(d_model, n_heads, 4 * d_model, dropout=0.0, batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)
        self.register_buffer("low", -torch.ones(obs_dim))
        self.register_buffer("high", torch.ones(obs_dim))

    def set_normalizer(self, observation: torch.Tensor) -> None:
        flat = observation.reshape(-1, observation.shape[-1])
        self.low.copy_(flat.min(0).values)
        self.high.copy_(flat.max(0).values)

    def normalize(self, observation: torch.Tensor) -> torch.Tensor:
        return 2 * (observation - self.low) / (self.high - self.low).clamp_min(1e-6) - 1

    def features(self, observation: torch.Tensor) -> torch.Tensor:
        return self.encoder(self.obs_in(self.normalize(observation)) + self.pos)[:, -1]
