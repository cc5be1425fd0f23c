"""Demonstration datasets: a flat TensorDict of steps, saved as a memmap.

Keys: ``observation`` [T, obs_dim], ``action`` [T, act_dim], ``episode`` [T] (episodes are
contiguous blocks), ``step`` [T] (index inside its episode), and ``("meta", ...)``: the
demonstrator's labels (``mode``, ``phase``, ``task``), kept for analysis (and ``task`` for balanced sampling) only. Training code must
drop ``meta`` (``training_view``). ``sim_state`` [T, S] (optional, float64): the simulator's flattened state
before each step, NaN-padded where episodes' scenes differ in size, for export and replay only.
"""
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

REQUIRED_KEYS = ("observation", "action", "episode", "step")
ANALYSIS_KEYS = ("meta", "sim_state")  # never reach training


def demos_to_tensordict(demos: list[dict]) -> TensorDict:
    """Stacks demonstrator outputs (dicts with observation, action and the optional labels phase [T],
    mode, task) into steps; the labels go under ``meta``."""
    if not demos:
        raise ValueError("no demonstrations to stack")
    lengths = torch.as_tensor([len(d["action"]) for d in demos])
    cat = lambda k, dt: torch.as_tensor(np.concatenate([d[k] for d in demos]), dtype=dt)  # noqa: E731
    meta = {}
    if all("phase" in d for d in demos):
        meta["phase"] = cat("phase", torch.int64)
    for label in ("mode", "task"):  # per-episode labels, repeated over the episode's steps
        if all(label in d for d in demos):
            meta[label] = torch.repeat_interleave(torch.as_tensor([int(d[label]) for d in demos]), lengths)
    td = TensorDict({
        "observation": cat("observation", torch.float32),
        "action": cat("action", torch.float32),
        "episode": torch.repeat_interleave(torch.arange(len(demos)), lengths),
        "step": torch.cat([torch.arange(int(n)) for n in lengths]),
    }, batch_size=[int(lengths.sum())])
    if meta:
        td.set("meta", TensorDict(meta, batch_size=td.batch_size))
    if all("sim_state" in d for d in demos):
        width = max(np.shape(d["sim_state"])[1] for d in demos)
        td.set("sim_state", torch.as_tensor(np.concatenate([
            np.pad(np.asarray(d["sim_state"], dtype=np.float64), ((0, 0), (0, width - np.shape(d["sim_state"])[1])),
                   constant_values=np.nan) for d in demos])))
    return td


def save_dataset(td: TensorDict, path: str | Path) -> None:
    td.memmap_(str(path))


def load_dataset(path: str | Path, obs_dim: int | None = None, action_dim: int | None = None) -> TensorDict:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no dataset at {path}")
    td = TensorDict.load_memmap(str(path))
    validate_dataset(td, obs_dim, action_dim)
    return td


def _expect(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(f"invalid dataset: {msg}")


def episode_bounds(episode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first step, one past the last step) of each contiguous episode block of a step dataset."""
    starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])
    return starts, np.r_[starts[1:], len(episode)]


def validate_dataset(td: TensorDict, obs_dim: int | None = None, action_dim: int | None = None) -> None:
    """Fails with the offending key, the shape found and the shape expected."""
    keys = set(td.keys())
    missing = [k for k in REQUIRED_KEYS if k not in keys]
    _expect(not missing, f"missing key(s) {missing}; found {sorted(map(str, keys))}")
    n = td.batch_size[0] if td.batch_dims else 0
    _expect(td.batch_dims == 1 and n > 0, f"expected a flat batch of steps [T], got batch_size {tuple(td.batch_size)}")
    for key, dim in (("observation", obs_dim), ("action", action_dim)):
        x = td.get(key)
        want = f"[{n}, {dim if dim is not None else 'D'}]"
        _expect(x.ndim == 2 and (dim is None or x.shape[1] == dim),
                f"key '{key}' has shape {list(x.shape)}, expected {want}")
        bad = ~torch.isfinite(x)
        if bad.any():
            rows = torch.nonzero(bad.any(1)).flatten()
            _expect(False, f"key '{key}' (shape {list(x.shape)}) has {int(bad.sum())} NaN/inf entries, "
                           f"first at step rows {rows[:5].tolist()}")
    for key in ("episode", "step"):
        x = td.get(key)
        _expect(x.shape == (n,) and not x.is_floating_point(),
                f"key '{key}' has shape {list(x.shape)} and dtype {x.dtype}, expected [{n}] integers")
    episode = td.get("episode")
    changes = int((episode[1:] != episode[:-1]).sum()) + 1
    _expect(changes == episode.unique().numel(), "key 'episode': episodes must be contiguous blocks of steps")


def training_view(td: TensorDict) -> TensorDict:
    """The dataset without the demonstrator's labels and simulator states."""
    return td.exclude(*ANALYSIS_KEYS)
