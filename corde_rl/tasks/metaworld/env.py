"""Meta-World tasks as one natively batched TorchRL env: N Sawyer envs, each with its task.

Row i runs task ``env_names[i % T]`` (balanced over the T tasks). Each reset draws the row's
goal / object variation (Meta-World's ``rand_vec``, with the task's own rejection rules) from the
row's generator, seeded with (seed, split, row), so the demonstrations' split and the evaluation
split never share a variation. Observation: Meta-World's 39 numbers, then the task's
one-hot (T numbers; none for one task). Success is Meta-World's ``info["success"]`` and ends the
episode (``terminated``); ``max_steps`` (Meta-World's ``max_path_length``, 500) truncates.
"""
from __future__ import annotations

import warnings

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

MW_OBS_DIM, MW_ACTION_DIM = 39, 4
SPLITS = {"demos": 0, "eval": 1}  # the generators' second seed word


def make_sawyer(env_name: str, seed: int):
    """One goal-observable Meta-World env (the MT benchmarks' observability)."""
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE as OBSERVABLE

    key = f"{env_name}-goal-observable"
    if key not in OBSERVABLE:
        known = sorted(k.removesuffix("-goal-observable") for k in OBSERVABLE)
        raise ValueError(f"env.env_names: '{env_name}' is not a Meta-World v3 env; known: {known}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return OBSERVABLE[key](seed=int(seed))


class MetaWorldEnv(EnvBase):
    """Writes ``observation`` [N, 39 + T], ``task_id`` [N], ``success``, ``action_clipped``,
    ``reward`` (Meta-World's) and ``done`` / ``terminated`` / ``truncated`` [N, 1]. ``_reset``
    resets only its rows."""

    batch_locked = True

    def __init__(self, *, env_names: list[str], num_envs: int = 1, max_steps: int = 500, split: str = "eval",
                 device="cpu", seed: int | None = None):
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        if not env_names:
            raise ValueError("env.env_names is empty: name at least one Meta-World env")
        if split not in SPLITS:
            raise ValueError(f"split must be one of {sorted(SPLITS)}, got '{split}'")
        if not 1 <= int(max_steps) <= 500:
            raise ValueError(f"env.max_steps must be in [1, 500] (Meta-World's max_path_length), got {max_steps}")
        self.env_names, self.max_steps, self.split = list(env_names), int(max_steps), split
        self.n_tasks = len(self.env_names)
        self.task_id = np.arange(num_envs) % self.n_tasks
        self.envs = [make_sawyer(self.env_names[t], 0) for t in self.task_id]
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self._obs = np.zeros((num_envs, MW_OBS_DIM))
        self.clipped_count = 0
        self._set_seed(seed)
        n, dev = (num_envs,), self.device
        flag = dict(shape=n + (1,), dtype=torch.bool, device=dev)
        self.obs_dim = MW_OBS_DIM + (self.n_tasks if self.n_tasks > 1 else 0)
        self.observation_spec = Composite(
            observation=Unbounded(n + (self.obs_dim,), dtype=torch.float32, device=dev),
            task_id=Unbounded(n, dtype=torch.int64, device=dev),
            success=Unbounded(**flag), action_clipped=Unbounded(**flag), shape=n, device=dev)
        self.action_spec = Bounded(-1.0, 1.0, n + (MW_ACTION_DIM,), dtype=torch.float32, device=dev)
        self.reward_spec = Unbounded(n + (1,), dtype=torch.float32, device=dev)
        self.done_spec = Composite(done=Unbounded(**flag), terminated=Unbounded(**flag),
                                   truncated=Unbounded(**flag), shape=n, device=dev)

    def observe(self, raw: np.ndarray, task_id) -> np.ndarray:
        """Meta-World observations [N, 39] and task ids [N] -> the policy's observation [N, obs_dim]."""
        if self.n_tasks == 1:
            return np.asarray(raw, dtype=np.float32)
        return np.concatenate([raw, np.eye(self.n_tasks)[np.asarray(task_id)]], -1).astype(np.float32)

    def _output(self, reward, success, clipped, truncated) -> TensorDict:
        col = lambda a: torch.as_tensor(a, dtype=torch.bool, device=self.device).unsqueeze(-1)  # noqa: E731
        return TensorDict({
            "observation": torch.as_tensor(self.observe(self._obs, self.task_id), device=self.device),
            "task_id": torch.as_tensor(self.task_id, device=self.device),
            "success": col(success), "action_clipped": col(clipped),
            "reward": torch.as_tensor(reward, dtype=torch.float32, device=self.device).unsqueeze(-1),
            "terminated": col(success), "truncated": col(truncated), "done": col(success | truncated),
        }, batch_size=self.batch_size, device=self.device)

    def reset_row(self, i: int) -> np.ndarray:
        env = self.envs[i]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obs, _ = env.reset()
        self.steps[i] = 0
        return obs

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        rows = np.arange(self.batch_size[0])
        if tensordict is not None and "_reset" in tensordict.keys():
            rows = np.nonzero(tensordict.get("_reset").reshape(-1).cpu().numpy())[0]
        for i in rows:
            self._obs[i] = self.reset_row(int(i))
        false = np.zeros(self.batch_size[0], dtype=bool)
        return self._output(np.zeros(len(false)), false, false, false).exclude("reward")

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy().astype(np.float64).reshape(-1, MW_ACTION_DIM)
        if not np.isfinite(action).all():
            raise ValueError("metaworld: the action has non-finite entries")
        applied = np.clip(action, -1.0, 1.0)
        clipped = (applied != action).any(1)
        self.clipped_count += int(clipped.sum())
        n = self.batch_size[0]
        reward, success = np.zeros(n), np.zeros(n, dtype=bool)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for i, env in enumerate(self.envs):
                if env.curr_path_length >= env.max_path_length:
                    continue  # an ended row the collector has not reset yet; it keeps its last output
                self._obs[i], reward[i], _, _, info = env.step(applied[i])
                success[i] = bool(info["success"])
        self.steps += 1
        return self._output(reward, success, clipped, (self.steps >= self.max_steps) & ~success)

    def close(self, *, raise_if_closed: bool = True) -> None:
        for env in self.envs:
            env.close()
        self.envs = []  # the MuJoCo models go with them
        super().close(raise_if_closed=raise_if_closed)

    def _set_seed(self, seed: int | None) -> None:
        base = 0 if seed is None else int(seed)
        for i, env in enumerate(self.envs):
            env.seed(int(np.random.SeedSequence([base, SPLITS[self.split], i]).generate_state(1)[0]))
            env._freeze_rand_vec, env.seeded_rand_vec = False, True  # variations from env.np_random
