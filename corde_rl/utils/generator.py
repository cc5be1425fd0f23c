"""A seedable random generator that follows the device it is asked for."""
import torch


class SeededGenerator:
    """``get(device)``: a ``torch.Generator`` on ``device`` seeded with ``seed`` (None: the global RNG).

    A new device (or ``manual_seed``) restarts the stream from the seed, so a rollout is reproducible.
    """

    def __init__(self, seed: int | None = None):
        self.manual_seed(seed)

    def manual_seed(self, seed: int | None) -> None:
        self.seed, self._generator = None if seed is None else int(seed), None

    def get(self, device) -> torch.Generator | None:
        if self.seed is None:
            return None
        if self._generator is None or self._generator.device != torch.device(device):
            self._generator = torch.Generator(device=device).manual_seed(self.seed)
        return self._generator
