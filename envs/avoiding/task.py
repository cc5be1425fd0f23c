"""Batched Avoiding simulation: N independent MuJoCo scenes stepped together.

Observation (4): the previous desired xy and the current end-effector xy.
Action (2): the change of the desired xy, clipped per axis to ``action_limit``.
An episode ends on success (end-effector y > FINISH_Y), on any rod-obstacle contact
(failure), or when ``max_steps`` is reached (truncation).
"""
from dataclasses import dataclass

import mujoco
import numpy as np

from corde_envs.avoiding.geometry import ACTION_LIMIT, FINISH_Y, MAX_STEPS, N_SUBSTEPS, START_XY
from corde_envs.avoiding.model import load_model
from corde_envs.avoiding.modes import ModeTracker


@dataclass
class StepResult:
    observation: np.ndarray  # [N, 4]
    success: np.ndarray  # [N] bool
    collision: np.ndarray  # [N] bool
    truncated: np.ndarray  # [N] bool
    clipped: np.ndarray  # [N] bool, the action was outside the limit and was clipped


class AvoidingTask:
    obs_dim = 4
    action_dim = 2

    def __init__(self, num_envs: int = 1, max_steps: int = MAX_STEPS,
                 action_limit: float = ACTION_LIMIT, start_noise: float = 0.0, seed: int | None = None):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.num_envs, self.max_steps, self.action_limit = num_envs, max_steps, action_limit
        self.start_noise = start_noise
        self.model = load_model()
        self.data = [mujoco.MjData(self.model) for _ in range(num_envs)]
        self.desired = np.zeros((num_envs, 2))
        self.prev_desired = np.zeros((num_envs, 2))
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.modes = ModeTracker(num_envs)
        self.n_clipped = 0
        self.rng = np.random.default_rng(seed)

    def seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    def ee_xy(self) -> np.ndarray:
        return np.stack([d.qpos[:2] for d in self.data])

    def observation(self) -> np.ndarray:
        return np.concatenate([self.prev_desired, self.ee_xy()], axis=1)

    def reset(self, mask: np.ndarray | None = None) -> np.ndarray:
        rows = np.arange(self.num_envs) if mask is None else np.nonzero(mask)[0]
        for i in rows:
            start = START_XY + self.rng.uniform(-1, 1, 2) * self.start_noise
            d = self.data[i]
            mujoco.mj_resetData(self.model, d)
            d.qpos[:2] = start
            d.ctrl[:] = start
            mujoco.mj_forward(self.model, d)
            self.desired[i] = self.prev_desired[i] = start
        self.steps[rows] = 0
        self.modes.reset(rows)
        self.modes.update(self.ee_xy())
        return self.observation()

    def step(self, action: np.ndarray) -> StepResult:
        action = np.asarray(action, dtype=np.float64).reshape(self.num_envs, self.action_dim)
        if not np.isfinite(action).all():
            raise ValueError(f"action has non-finite entries in rows {np.nonzero(~np.isfinite(action).all(1))[0].tolist()}")
        clipped_action = np.clip(action, -self.action_limit, self.action_limit)
        clipped = (clipped_action != action).any(1)
        self.n_clipped += int(clipped.sum())
        self.prev_desired = self.desired.copy()
        self.desired = self.desired + clipped_action
        collision = np.zeros(self.num_envs, dtype=bool)
        for i, d in enumerate(self.data):
            d.ctrl[:] = self.desired[i]
            mujoco.mj_step(self.model, d, nstep=N_SUBSTEPS)
            collision[i] = d.ncon > 0
        self.steps += 1
        xy = self.ee_xy()
        self.modes.update(xy)
        success = (xy[:, 1] > FINISH_Y) & ~collision
        truncated = (self.steps >= self.max_steps) & ~success & ~collision
        return StepResult(self.observation(), success, collision, truncated, clipped)
