"""Replay buffer over demonstrations, sampling windows that stay inside one episode.

Each sample is anchored at a step t of some episode and carries ``n_obs_steps``
observations (t - n_obs_steps + 1 .. t) and a ``horizon``-long action chunk (t .. t +
horizon - 1). Indices outside the episode are clamped to its first or last step, so the
history is padded with the first observation and the chunk with the last action
(Diffusion Policy's convention); ``action_is_pad`` marks the padded chunk entries.
"""
import torch
from tensordict import TensorDictBase
from torchrl.data import LazyMemmapStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import Sampler
from torchrl.envs import Transform

from corde_rl.data.dataset import training_view
from corde_rl.utils.distributed import randint_rows, shard_rows


class EpisodeWindowSampler(Sampler):
    """Samples anchor steps (uniformly, or by per-step ``weights``) and returns [B, n_obs_steps + horizon - 1] indices."""

    def __init__(self, n_obs_steps: int, horizon: int, *, episode_key: str = "episode", generator=None,
                 weights: torch.Tensor | None = None):
        super().__init__()
        if n_obs_steps < 1 or horizon < 1:
            raise ValueError(f"n_obs_steps and horizon must be >= 1, got {n_obs_steps}, {horizon}")
        self.n_obs_steps, self.horizon, self.episode_key = n_obs_steps, horizon, episode_key
        self.generator = generator
        self.weights = None if weights is None else torch.as_tensor(weights, dtype=torch.float64)
        self._bounds = None

    def extend(self, index) -> None:
        self._bounds = None

    def _episode_bounds(self, storage) -> tuple[torch.Tensor, torch.Tensor]:
        if self._bounds is None:
            episode = storage[: len(storage)].get(self.episode_key)
            new = torch.ones_like(episode, dtype=torch.bool)
            new[1:] = episode[1:] != episode[:-1]
            starts = torch.nonzero(new).flatten()
            ends = torch.cat([starts[1:], torch.tensor([len(episode)])])
            block = torch.cumsum(new.long(), 0) - 1
            self._bounds = (starts[block], ends[block] - 1)
        return self._bounds

    def sample(self, storage, batch_size: int):
        first, last = self._episode_bounds(storage)
        if self.weights is None:
            anchor = randint_rows(0, len(first), n=batch_size, generator=self.generator)
        elif len(self.weights) != len(first):
            raise ValueError(f"the sampler has {len(self.weights)} step weights for {len(first)} stored steps")
        else:
            anchor = shard_rows(lambda n: torch.multinomial(self.weights, n, replacement=True, generator=self.generator),
                                batch_size)
        offsets = torch.arange(-(self.n_obs_steps - 1), self.horizon)
        index = anchor[:, None] + offsets[None]
        index = torch.maximum(torch.minimum(index, last[anchor, None]), first[anchor, None])
        return index, {}

    def _empty(self):
        self._bounds = None

    def dumps(self, path):
        pass

    def loads(self, path):
        pass

    def state_dict(self):
        return {}

    def load_state_dict(self, state_dict):
        pass


class SplitWindow(Transform):
    """[B, L] windows -> observation [B, n_obs, D], action [B, horizon, A], action_is_pad [B, horizon]."""

    def __init__(self, n_obs_steps: int, obs_key="observation", action_key="action", step_key="step"):
        super().__init__()
        self.n_obs_steps, self.obs_key, self.action_key, self.step_key = n_obs_steps, obs_key, action_key, step_key

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        n = self.n_obs_steps
        step = td.get(self.step_key)
        chunk_steps = step[:, n - 1:]
        is_pad = torch.zeros_like(chunk_steps, dtype=torch.bool)
        is_pad[:, 1:] = chunk_steps[:, 1:] == chunk_steps[:, :-1]
        out = td[:, n - 1].exclude(self.obs_key, self.action_key, "index")
        out.set(self.obs_key, td.get(self.obs_key)[:, :n])
        out.set(self.action_key, td.get(self.action_key)[:, n - 1:])
        out.set("action_is_pad", is_pad)
        return out


def balanced_weights(groups: torch.Tensor, group_weights: dict[int, float] | None = None) -> torch.Tensor:
    """Per-step weights [T] that give every group (e.g. a task) the same total mass, or the mass
    ``group_weights[g]`` (groups left out of it get none: e.g. distillation on a subset of tasks)."""
    values, inverse, counts = torch.unique(groups, return_inverse=True, return_counts=True)
    weights = 1.0 / counts[inverse].to(torch.float64)
    if group_weights is None:
        return weights
    unknown = set(group_weights) - set(values.tolist())
    if unknown:
        raise ValueError(f"group_weights names groups {sorted(unknown)} that the data lacks (it has {values.tolist()})")
    if any(w < 0 for w in group_weights.values()) or not sum(group_weights.values()) > 0:
        raise ValueError(f"group_weights must be >= 0 with a positive sum, got {group_weights}")
    mass = torch.tensor([float(group_weights.get(int(v), 0.0)) for v in values], dtype=torch.float64)
    return weights * mass[inverse]


def make_replay_buffer(dataset: TensorDictBase, *, n_obs_steps: int, horizon: int, batch_size: int,
                       scratch_dir: str | None = None, generator=None, balance_key=("meta", "task"),
                       group_weights: dict[int, float] | None = None) -> TensorDictReplayBuffer:
    """Memmap-backed buffer holding ``dataset`` (without its ``meta`` labels and ``sim_state``). Where the dataset has
    ``balance_key`` (multi-task demonstrations: each step's task), windows are drawn with every
    task equally likely, whatever its number of steps, or with the tasks' ``group_weights``
    ({task index: mass}; tasks left out are never drawn)."""
    data = training_view(dataset)
    has_groups = balance_key in dataset.keys(True)
    if group_weights is not None and not has_groups:
        raise ValueError(f"group_weights given, but the dataset has no {balance_key} labels to weight by")
    weights = balanced_weights(dataset.get(balance_key), group_weights) if has_groups else None
    buffer = TensorDictReplayBuffer(
        storage=LazyMemmapStorage(len(data), scratch_dir=scratch_dir),
        sampler=EpisodeWindowSampler(n_obs_steps, horizon, generator=generator, weights=weights),
        transform=SplitWindow(n_obs_steps),
        batch_size=batch_size,
    )
    buffer.extend(data)
    return buffer
