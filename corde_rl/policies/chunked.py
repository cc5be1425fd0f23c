"""A TensorDict actor that executes action chunks open-loop and replans per env.

The current plan (the whole predicted chunk) and the position in it travel in the
tensordict (``action_chunk``, ``chunk_step``), kept across steps by the ``TensorDictPrimer``
from ``chunk_primer``, so the actor itself is stateless and works in any TorchRL collector.
An env replans when it has executed ``n_action_steps`` of its plan or was just reset
(``is_init``). With ``warm_start`` the replanning env passes the unexecuted rest of its plan
(shifted to the front, padded with its last action) to ``predict_chunk`` as a warm start.
"""
from typing import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Unbounded
from torchrl.envs import TensorDictPrimer


def chunk_primer(horizon: int, action_dim: int, device="cpu") -> TensorDictPrimer:
    return TensorDictPrimer(
        action_chunk=Unbounded((horizon, action_dim), device=device),
        chunk_step=Unbounded((), dtype=torch.int64, device=device),
        default_value=0,
        expand_specs=True,
    )


def shift_plan(plan: torch.Tensor, executed: int) -> torch.Tensor:
    """[n, H, A] -> the plan's unexecuted rest at the front, padded with its last action."""
    rest = plan[:, executed:]
    pad = rest[:, -1:].expand(-1, plan.shape[1] - rest.shape[1], -1)
    return torch.cat([rest, pad], dim=1)


class ChunkedActor(TensorDictModuleBase):
    """Wraps ``predict_chunk(observation [n, n_obs, O], warm_chunk [n, H, A] or None) -> [n, H, A]``."""

    def __init__(self, predict_chunk: Callable, n_action_steps: int, warm_start: bool = False,
                 observation_key="observation", action_key="action"):
        super().__init__()
        self.predict_chunk, self.n_action_steps, self.warm_start = predict_chunk, n_action_steps, warm_start
        self.observation_key, self.action_key = observation_key, action_key
        self.in_keys = [observation_key, "is_init", "action_chunk", "chunk_step"]
        self.out_keys = [action_key, "action_chunk", "chunk_step"]

    def _replan(self, obs, chunk, rows, warm: bool) -> None:
        if rows.any():
            previous = shift_plan(chunk[rows], self.n_action_steps) if warm else None
            chunk[rows] = self.predict_chunk(obs[rows], previous).to(chunk)

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        chunk = td.get("action_chunk").clone()
        step = td.get("chunk_step").clone()
        obs = td.get(self.observation_key)
        fresh = td.get("is_init").reshape(step.shape)
        due = ~fresh & (step >= self.n_action_steps)
        self._replan(obs, chunk, fresh, warm=False)
        self._replan(obs, chunk, due, warm=self.warm_start)
        step[fresh | due] = 0
        rows = torch.arange(step.numel(), device=step.device)
        td.set(self.action_key, chunk[rows, step])
        td.set("action_chunk", chunk)
        td.set("chunk_step", step + 1)
        return td
