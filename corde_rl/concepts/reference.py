"""Reference concept "encoders" for ablations; neither is learnt from data.

``OracleConcepts``: the demonstrator's phase (which obstacle row the end effector has reached,
read off the observation with the demonstrator's own rule) as a one-hot p(c|o). It uses
privileged task knowledge: a diagnostic upper reference, never a method.
``UniformConcepts``: p(c|o) uniform, so gamma = 0 and lambda = 0 (CoRDE without its prior).
"""
import torch
from torch import nn
from corde_rl.utils.registry import register_kind


@register_kind("oracle")
class OracleConcepts(nn.Module):
    def __init__(self, boundaries: tuple[float, ...], coordinate: int):
        super().__init__()
        if list(boundaries) != sorted(boundaries) or not boundaries:
            raise ValueError(f"phase boundaries must be a non-empty increasing sequence, got {boundaries}")
        self.hparams = dict(boundaries=tuple(float(b) for b in boundaries), coordinate=int(coordinate))
        self.coordinate, self.n_concepts = int(coordinate), len(boundaries) + 1
        self.register_buffer("boundaries", torch.tensor(boundaries, dtype=torch.float32))

    def phase(self, observation: torch.Tensor) -> torch.Tensor:
        """Raw history [B, n, O] -> phase index [B] of the latest step (np.searchsorted, side='left')."""
        return torch.bucketize(observation[:, -1, self.coordinate].contiguous(), self.boundaries)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return nn.functional.one_hot(self.phase(observation), self.n_concepts).to(observation.dtype)


@register_kind("none")
class UniformConcepts(nn.Module):
    def __init__(self, n_concepts: int):
        super().__init__()
        if n_concepts < 1:
            raise ValueError(f"n_concepts must be >= 1, got {n_concepts}")
        self.hparams = dict(n_concepts=int(n_concepts))
        self.n_concepts = int(n_concepts)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return observation.new_full((observation.shape[0], self.n_concepts), 1.0 / self.n_concepts)
