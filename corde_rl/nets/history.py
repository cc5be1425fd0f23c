"""A non-causal transformer over an observation history: [B, n, O] -> the latest step's feature [B, d]."""
import torch
from torch import nn


class ObservationTransformer(nn.Module):
    def __init__(self, *, obs_dim: int, n_obs_steps: int, d_model: int = 64, n_layers: int = 2, n_heads: int = 4):
        super().__init__()
        self.obs_in = nn.Linear(obs_dim, d_model)
        self.pos = nn.Parameter(torch.randn(n_obs_steps, d_model) * 0.02)
        layer = nn.TransformerEncoderLayer(d_model, n_heads, 4 * d_model, dropout=0.0, batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)

    def encode(self, observation: torch.Tensor) -> torch.Tensor:
        """Normalised history [B, n, O] -> [B, d]."""
        return self.encoder(self.obs_in(observation) + self.pos)[:, -1]
