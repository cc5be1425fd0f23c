"""A LIBERO suite as one natively batched TorchRL env (headless, state only).

Row i (``first_row + i`` of an evaluation run in blocks) runs task ``i % T`` of the suite's T tasks. On the
evaluation split, row i's first episode starts from LIBERO's fixed initial state ``i // T`` (mod 50) of its
task, so 500 rows run each of the 50 states of each task once, at every seed, as LIBERO evaluates (the seed
varies the soft reset and the policy's noise); on the demonstration split a start is drawn by the task's own placement sampler
(``Scene.reset_sampled``), and on the evaluation split too with ``sampled_starts`` (its own seeds: starts of the
demonstrations' kind, none of them a demonstration's). The rows of one task share one simulator (``Scene``: snapshots swapped in per
step). On the evaluation split a row plays one episode per seed (``hold_ended``): once it has ended, the
collector's resets of that row leave it as it ended and it is not simulated again, so no time goes on episodes
an evaluation does not score. Observation: the scene's features, then the task's one-hot. Success is LIBERO's goal check and ends
the episode (``terminated``); ``max_steps`` (LIBERO's horizon for the suite) truncates. Action: OSC_POSE,
7 numbers in [-1, 1] (a delta of at most 5 cm and 0.5 rad per step, then the gripper: -1 open, 1 closed).
"""
from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from corde_rl.tasks.libero.scene import Scene, feature_dim
from corde_rl.tasks.libero.suites import N_INIT_STATES, suite_tasks

ACTION_DIM = 7
SPLITS = ("eval", "demos")


class LiberoEnv(EnvBase):
    """Writes ``observation`` [N, obs_dim], ``task_id`` [N], ``init_state`` [N] (the fixed state's index; -1
    for a sampled start), ``success``, ``action_clipped``, ``partial`` (truncated with some of the goal's predicates
    true: a multi-stage task half done), ``reward`` (1 at success) and ``done`` / ``terminated`` / ``truncated``
    [N, 1]. ``_reset`` resets only its rows."""

    batch_locked = True

    def __init__(self, *, suite: str, num_envs: int = 1, max_steps: int, entity_slots: int, joint_slots: int,
                 neighbour_slots: int = 0, split: str = "eval", device="cpu", seed: int | None = None, first_row: int = 0,
                 hold_ended: bool | None = None, sampled_starts: bool = False):
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got '{split}'")
        self.task_specs = suite_tasks(suite)
        self.n_tasks, self.max_steps, self.split = len(self.task_specs), int(max_steps), split
        self.sampled_starts = bool(sampled_starts)  # eval split from the placement sampler, not LIBERO's fixed starts
        self.global_row = int(first_row) + np.arange(num_envs)
        self.task_id = self.global_row % self.n_tasks
        self.scenes = {int(t): Scene(self.task_specs[t], entity_slots=entity_slots, joint_slots=joint_slots,
                                     neighbour_slots=neighbour_slots) for t in sorted(set(self.task_id.tolist()))}
        self.rows: list[tuple | None] = [None] * num_envs
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.init_index = np.full(num_envs, -1, dtype=np.int64)
        self.episodes = np.zeros(num_envs, dtype=np.int64)  # episodes each row has started (sampled starts)
        self.finished = np.zeros(num_envs, dtype=bool)
        self.hold_ended = split == "eval" if hold_ended is None else bool(hold_ended)
        self.held = np.zeros(num_envs, dtype=bool)  # rows whose one episode has ended (``hold_ended``)
        self.clipped_count = 0
        self.obs_dim = feature_dim(entity_slots, joint_slots, neighbour_slots) + self.n_tasks
        self._features = np.zeros((num_envs, self.obs_dim - self.n_tasks))
        self._set_seed(seed)
        n, dev = (num_envs,), self.device
        flag = dict(shape=n + (1,), dtype=torch.bool, device=dev)
        self.observation_spec = Composite(
            observation=Unbounded(n + (self.obs_dim,), dtype=torch.float32, device=dev),
            task_id=Unbounded(n, dtype=torch.int64, device=dev), init_state=Unbounded(n, dtype=torch.int64, device=dev),
            success=Unbounded(**flag), action_clipped=Unbounded(**flag), partial=Unbounded(**flag), shape=n,
            device=dev)
        self.action_spec = Bounded(-1.0, 1.0, n + (ACTION_DIM,), dtype=torch.float32, device=dev)
        self.reward_spec = Unbounded(n + (1,), dtype=torch.float32, device=dev)
        self.done_spec = Composite(done=Unbounded(**flag), terminated=Unbounded(**flag),
                                   truncated=Unbounded(**flag), shape=n, device=dev)

    def observe(self, features: np.ndarray, task_id) -> np.ndarray:
        return np.concatenate([features, np.eye(self.n_tasks)[np.asarray(task_id)]], -1).astype(np.float32)

    def _output(self, success, clipped, truncated, partial) -> TensorDict:
        col = lambda a: torch.as_tensor(a, dtype=torch.bool, device=self.device).unsqueeze(-1)  # noqa: E731
        return TensorDict({
            "observation": torch.as_tensor(self.observe(self._features, self.task_id), device=self.device),
            "task_id": torch.as_tensor(self.task_id, device=self.device),
            "init_state": torch.as_tensor(self.init_index, device=self.device),
            "success": col(success), "action_clipped": col(clipped), "partial": col(partial),
            "reward": torch.as_tensor(success, dtype=torch.float32, device=self.device).unsqueeze(-1),
            "terminated": col(success), "truncated": col(truncated), "done": col(success | truncated),
        }, batch_size=self.batch_size, device=self.device)

    def reset_row(self, i: int) -> None:
        scene = self.scenes[int(self.task_id[i])]
        if self.split == "eval" and not self.sampled_starts:
            k = int((self.global_row[i] // self.n_tasks + self.episodes[i] * -(-self.batch_size[0] // self.n_tasks))
                    % N_INIT_STATES)
            scene.reset_to(self.task_specs[self.task_id[i]].init_states()[k], seed=self.row_seed(i))
            self.init_index[i] = k
        else:
            scene.reset_sampled(self.row_seed(i))
            self.init_index[i] = -1
        self.episodes[i] += 1
        self.rows[i], self.steps[i], self.finished[i] = scene.snapshot(), 0, False
        self._features[i] = scene.features()

    def row_seed(self, i: int) -> int:
        """numpy's seed for row i's next start: (seed, split, row, episode), disjoint between the splits."""
        words = [self.base_seed, SPLITS.index(self.split), int(self.global_row[i]), int(self.episodes[i])]
        return int(np.random.SeedSequence(words).generate_state(1)[0])

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        rows = np.arange(self.batch_size[0])
        if tensordict is not None and "_reset" in tensordict.keys():
            rows = np.nonzero(tensordict.get("_reset").reshape(-1).cpu().numpy())[0]
            if self.hold_ended:
                self.held[rows] |= self.finished[rows]
                rows = rows[~self.held[rows]]
        else:
            self.held[:] = False
        for i in rows:
            self.reset_row(int(i))
        false = np.zeros(self.batch_size[0], dtype=bool)
        return self._output(false, false, false, false).exclude("reward")

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy().astype(np.float64).reshape(-1, ACTION_DIM)
        if not np.isfinite(action).all():
            raise ValueError("libero: the action has non-finite entries")
        applied = np.clip(action, -1.0, 1.0)
        clipped = (applied != action).any(1)
        self.clipped_count += int(clipped.sum())
        success, partial = np.zeros(self.batch_size[0], dtype=bool), np.zeros(self.batch_size[0], dtype=bool)
        for i in range(self.batch_size[0]):
            if self.finished[i]:
                continue  # an ended row the collector has not reset yet keeps its last output
            scene = self.scenes[int(self.task_id[i])]
            scene.restore(self.rows[i])
            scene.step(applied[i])
            success[i] = scene.success()
            if not success[i] and self.steps[i] + 1 >= self.max_steps:  # truncated now: how far the goal got
                partial[i] = any(scene.goal_status())
            self.rows[i], self._features[i] = scene.snapshot(), scene.features()
        self.steps += 1
        truncated = (self.steps >= self.max_steps) & ~success & ~self.held
        self.finished |= success | truncated
        return self._output(success, clipped, truncated, partial)

    def close(self, *, raise_if_closed: bool = True) -> None:
        for scene in self.scenes.values():
            scene.close()
        self.scenes = {}
        super().close(raise_if_closed=raise_if_closed)

    def _set_seed(self, seed: int | None) -> None:
        """Restarts every row's sequence of starts (a rerun with the seed gives the same episodes)."""
        self.base_seed = 0 if seed is None else int(seed)
        self.episodes[:] = 0
        self.held[:] = False
