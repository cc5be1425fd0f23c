"""HiMaCon-style concept encoder (after Liu et al., NeurIPS 2025), small and state-based.

A non-causal transformer over the observation history gives a unit concept vector per step.
Training (``HiMaConLoss``), on the demonstrations alone: cross-modal mask-and-predict (the
concept vector plus one modality of the state must predict the other), multi-horizon sub-goal
prediction (the displacement ``h`` steps ahead, for each h; a horizon counts only where the
concept vectors at t and t+h agree above a coherence threshold, i.e. within one concept
segment), and repulsion between time steps (a uniformity loss on the sphere). The encoder
outputs vectors, not clusters: ``fit_centroids`` runs spherical k-means on the demonstrations'
vectors, and ``p(c|o) = softmax(cos(v, centroid_c) / tau)``.
"""
import torch
import torch.nn.functional as F
from torch import nn

from corde_rl.concepts.history import HistoryTransformer
from corde_rl.utils.registry import register_kind


@register_kind("himacon")
class HiMaConEncoder(HistoryTransformer):
    def __init__(self, *, obs_dim: int, n_obs_steps: int, n_concepts: int = 8, d_model: int = 64,
                 n_layers: int = 2, n_heads: int = 4, d_concept: int = 16, tau: float = 0.1, blind_tail: int = 0):
        super().__init__(obs_dim=obs_dim, n_obs_steps=n_obs_steps, n_concepts=n_concepts, tau=tau, d_model=d_model,
                         n_layers=n_layers, n_heads=n_heads, blind_tail=blind_tail)
        self.hparams = dict(obs_dim=obs_dim, n_obs_steps=n_obs_steps, n_concepts=n_concepts, d_model=d_model,
                            n_layers=n_layers, n_heads=n_heads, d_concept=d_concept, tau=tau, blind_tail=blind_tail)
        self.head = nn.Linear(d_model, d_concept)
        self.register_buffer("centroids", F.normalize(torch.randn(n_concepts, d_concept), dim=-1))

    def vectors(self, observation: torch.Tensor) -> torch.Tensor:
        """Raw history [B, n, O] -> unit concept vectors [B, d_concept]."""
        return F.normalize(self.head(self.features(observation)), dim=-1)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.vectors(observation) @ self.centroids.T / self.tau, dim=-1)

    @torch.no_grad()
    def fit_centroids(self, vectors: torch.Tensor, iters: int = 50, generator: torch.Generator | None = None) -> None:
        self.centroids.copy_(spherical_kmeans(vectors, self.n_concepts, iters, generator))


def spherical_kmeans(vectors: torch.Tensor, k: int, iters: int = 50,
                     generator: torch.Generator | None = None) -> torch.Tensor:
    """Unit centroids [k, d] maximising sum_i max_c cos(v_i, m_c); k-means++ seeding on 1 - cos."""
    v = F.normalize(vectors, dim=-1)
    if len(v) < k:
        raise ValueError(f"spherical k-means needs at least k={k} vectors, got {len(v)}")
    first = torch.randint(len(v), (1,), generator=generator, device="cpu").item()
    centroids = [v[first]]
    for _ in range(1, k):
        distance = (1 - (v @ torch.stack(centroids).T).max(-1).values).clamp_min(0)
        probs = distance / distance.sum() if distance.sum() > 0 else torch.full_like(distance, 1 / len(v))
        centroids.append(v[torch.multinomial(probs.cpu(), 1, generator=generator).item()])
    m = torch.stack(centroids)
    for _ in range(iters):
        assign = (v @ m.T).argmax(-1)
        sums = torch.zeros_like(m).index_add_(0, assign, v)
        empty = sums.norm(dim=-1) < 1e-8
        m = torch.where(empty[:, None], m, F.normalize(sums, dim=-1))
    return m


class HiMaConLoss(nn.Module):
    """Cross-modal mask-and-predict + coherent multi-horizon sub-goals + time-step repulsion."""

    def __init__(self, encoder: HiMaConEncoder, *, obs_dim: int, modalities: tuple[tuple[int, int], ...],
                 horizons: tuple[int, ...], coherence: float = 0.5, repulsion_weight: float = 0.1, hidden: int = 128):
        super().__init__()
        covered = sorted(i for lo, hi in modalities for i in range(lo, hi))
        if covered != list(range(obs_dim)):
            raise ValueError(f"modalities {modalities} must split the {obs_dim} state dims into disjoint ranges")
        self.encoder, self.modalities, self.horizons = encoder, modalities, tuple(horizons)
        self.coherence, self.repulsion_weight = coherence, repulsion_weight
        d = encoder.head.out_features
        mlp = lambda i, o: nn.Sequential(nn.Linear(i, hidden), nn.Mish(), nn.Linear(hidden, o))  # noqa: E731
        self.cross = nn.ModuleList(mlp(d + obs_dim - (hi - lo), hi - lo) for lo, hi in modalities)
        self.subgoal = nn.ModuleList(mlp(d, obs_dim) for _ in horizons)

    def forward(self, observation: torch.Tensor, futures: list[torch.Tensor]) -> dict:
        """``futures[j]``: the raw history [B, n, O] ``horizons[j]`` steps ahead in the same episode."""
        enc = self.encoder
        v = enc.vectors(observation)
        state = enc.normalize(observation[:, -1])
        cross = 0.0
        for (lo, hi), head in zip(self.modalities, self.cross):
            visible = torch.cat([state[:, :lo], state[:, hi:]], -1)
            cross = cross + F.mse_loss(head(torch.cat([v, visible], -1)), state[:, lo:hi])
        subgoal = 0.0
        for future, head in zip(futures, self.subgoal):
            with torch.no_grad():
                coherent = ((v * enc.vectors(future)).sum(-1) > self.coherence).float()
            error = (head(v) - (enc.normalize(future[:, -1]) - state)).pow(2).mean(-1)
            subgoal = subgoal + (coherent * error).sum() / coherent.sum().clamp_min(1.0)
        repulsion = torch.logsumexp(-2 * torch.cdist(v, v).pow(2), dim=-1).mean()
        return {"cross_modal": cross, "subgoal": subgoal, "repulsion": self.repulsion_weight * repulsion}
