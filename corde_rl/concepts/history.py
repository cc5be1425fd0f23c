"""The shared body of the learnt concept encoders: a transformer over the history, own normaliser."""
import torch

from corde_rl.nets.history import ObservationTransformer


class HistoryTransformer(ObservationTransformer):
    """Raw history [B, n, O] -> min-max normalised -> transformer -> the latest step's feature [B, d].

    Subclasses turn the feature into ``p(c|o)`` over ``n_concepts`` with temperature ``tau``.
    """

    def __init__(self, *, obs_dim: int, n_obs_steps: int, n_concepts: int, tau: float, d_model: int = 64,
                 n_layers: int = 2, n_heads: int = 4, blind_tail: int = 0):
        if n_concepts < 2:
            raise ValueError(f"n_concepts must be >= 2, got {n_concepts}")
        if not 0 <= blind_tail < obs_dim:
            raise ValueError(f"blind_tail={blind_tail} must leave some of the {obs_dim} observation dims")
        super().__init__(obs_dim=obs_dim - blind_tail, n_obs_steps=n_obs_steps, d_model=d_model, n_layers=n_layers,
                         n_heads=n_heads)
        self.n_concepts, self.tau = n_concepts, tau
        self.seen_dim = obs_dim - blind_tail  # the dims it reads: all but the task id tail when task-blind
        self.register_buffer("low", -torch.ones(obs_dim))
        self.register_buffer("high", torch.ones(obs_dim))

    def set_normalizer(self, observation: torch.Tensor) -> None:
        flat = observation.reshape(-1, observation.shape[-1])
        self.low.copy_(flat.min(0).values)
        self.high.copy_(flat.max(0).values)

    def normalize(self, observation: torch.Tensor) -> torch.Tensor:
        return 2 * (observation - self.low) / (self.high - self.low).clamp_min(1e-6) - 1

    def features(self, observation: torch.Tensor) -> torch.Tensor:
        return self.encode(self.normalize(observation)[..., :self.seen_dim])
