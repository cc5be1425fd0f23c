"""A TensorDict actor that executes action chunks open-loop and replans per env.

The chunk being executed and the position in it travel in the tensordict
(``action_chunk``, ``chunk_step``), kept across steps by the ``TensorDictPrimer`` from
``chunk_primer``, so the actor itself is stateless and works in any TorchRL collector.
An env replans when its chunk is used up or it was just reset (``is_init``).
"""
from typing import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Unbounded
from torchrl.envs import TensorDictPrimer


def chunk_primer(n_action_steps: int, action_dim: int, device="cpu") -> TensorDictPrimer:
    return TensorDictPrimer(
        action_chunk=Unbounded((n_action_steps, action_dim), device=device),
        chunk_step=Unbounded((), dtype=torch.int64, device=device),
        default_value=0,
        expand_specs=True,
    )


class ChunkedActor(TensorDictModuleBase):
    """Wraps ``predict_chunk(observation [n, n_obs, O]) -> [n, >= n_action_steps, A]``."""

    def __init__(self, predict_chunk: Callable[[torch.Tensor], torch.Tensor], n_action_steps: int,
                 observation_key="observation", action_key="action"):
        super().__init__()
        self.predict_chunk, self.n_action_steps = predict_chunk, n_action_steps
        self.observation_key, self.action_key = observation_key, action_key
        self.in_keys = [observation_key, "is_init", "action_chunk", "chunk_step"]
        self.out_keys = [action_key, "action_chunk", "chunk_step"]
        self.n_replans = 0

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        chunk = td.get("action_chunk").clone()
        step = td.get("chunk_step").clone()
        replan = td.get("is_init").reshape(step.shape) | (step >= self.n_action_steps)
        if replan.any():
            new = self.predict_chunk(td.get(self.observation_key)[replan])
            chunk[replan] = new[:, : self.n_action_steps].to(chunk)
            step[replan] = 0
            self.n_replans += int(replan.sum())
        rows = torch.arange(step.numel(), device=step.device)
        td.set(self.action_key, chunk[rows, step])
        td.set("action_chunk", chunk)
        td.set("chunk_step", step + 1)
        return td
