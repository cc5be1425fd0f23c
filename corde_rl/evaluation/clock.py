"""The policy's own wall time during a rollout, written into the collected batch so that it comes back from
worker processes too: each call's time, split evenly over the rows it acted for (``POLICY_SECONDS``)."""
import time

import torch
from tensordict.nn import TensorDictModuleBase

POLICY_SECONDS = "policy_seconds"


def _sync(device) -> None:
    if device is not None and torch.device(device).type == "cuda":
        torch.cuda.synchronize(device)


class PolicyClock(TensorDictModuleBase):
    """``actor`` with the wall time of its calls added up (``seconds``, ``calls``) and written per row."""

    def __init__(self, actor, device=None):
        super().__init__()
        self.actor, self.device = actor, device
        self.in_keys = list(actor.in_keys)
        self.out_keys = list(actor.out_keys) + [POLICY_SECONDS]
        self.reset()

    def reset(self) -> None:
        self.seconds, self.calls = 0.0, 0

    def manual_seed(self, seed) -> None:
        self.actor.manual_seed(seed)

    def primer(self, device=None):
        return self.actor.primer(device=device)

    def forward(self, td):
        _sync(self.device)
        start = time.perf_counter()
        out = self.actor(td)
        _sync(self.device)
        elapsed = time.perf_counter() - start
        self.seconds += elapsed
        self.calls += 1
        rows = max(out.batch_size.numel(), 1)
        out.set(POLICY_SECONDS, torch.full(out.batch_size, elapsed / rows, dtype=torch.float64, device=out.device))
        return out


def clocked(actor, device=None) -> PolicyClock:
    return actor if isinstance(actor, PolicyClock) else PolicyClock(actor, device)
