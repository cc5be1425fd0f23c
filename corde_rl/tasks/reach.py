"""Reach: a tiny two-goal MuJoCo task (2 modes, 2 phases), cheap enough for smoke runs and tests.

A disc on two slide joints in a plane follows a desired xy through a critically damped
position servo. It starts at the origin (plus ``start_noise``) and has to come within
``goal_radius`` of either goal, left (-0.3, 0.4) or right (0.3, 0.4).

Observation (4): the disc's x, y and its velocity vx, vy (m, m/s); the desired xy is not observed.
Action (2): the change of the desired xy per step, clipped per axis to ``action_limit``.
Mode: -1 until the disc commits to a side, then fixed: the first step it is at ``|x| >= COMMIT_X``
(or within a goal, if that comes first) sets 0 (left, x < 0) or 1 (right).
Phase (analysis only): 0 while y <= 0.2, 1 after.
"""
from __future__ import annotations

import mujoco
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from corde_rl.tasks.base import Task
from corde_rl.tasks.registry import register_task

TASK_NAMES = ("reach",)  # the tasks this module registers (corde_rl.tasks.registry)
GOALS = np.array([[-0.3, 0.4], [0.3, 0.4]])  # mode 0: left, mode 1: right
COMMIT_X = 0.1  # |x| at which the disc has committed to a side (its mode)
PHASE_Y = 0.2  # phase 0 while y <= PHASE_Y, 1 after
N_SUBSTEPS = 5  # 10 ms physics steps per env step (20 Hz control)
MASS, KP = 0.1, 40.0  # the servo: 20 rad/s, critically damped
DISC = ('<body name="disc{i}" pos="0 0 0.01"><joint name="x{i}" type="slide" axis="1 0 0"/>'
        '<joint name="y{i}" type="slide" axis="0 1 0"/><geom type="cylinder" size="0.02 0.01" mass="{mass}" '
        'contype="0" conaffinity="0"/></body>')
SERVO = ('<position joint="x{i}" kp="{kp}" kv="{kv}" ctrllimited="false"/>'
         '<position joint="y{i}" kp="{kp}" kv="{kv}" ctrllimited="false"/>')


def reach_xml(num_envs: int = 1) -> str:
    """MJCF of ``num_envs`` independent discs (no contacts) in one scene, stepped by one mj_step."""
    gains = dict(mass=MASS, kp=KP, kv=2 * (KP * MASS) ** 0.5)
    each = lambda part: "\n    ".join(part.format(i=i, **gains) for i in range(num_envs))  # noqa: E731
    return (f'<mujoco model="reach">\n  <option timestep="0.01" gravity="0 0 0" integrator="implicitfast"/>\n'
            f'  <worldbody>\n    {each(DISC)}\n  </worldbody>\n'
            f'  <actuator>\n    {each(SERVO)}\n  </actuator>\n</mujoco>\n')


class ReachEnv(EnvBase):
    """The reach task as a natively batched TorchRL env: N MuJoCo discs in one scene, stepped together.

    Writes ``observation`` [N, 4] (x, y, vx, vy), ``reward`` (1 on success), ``success``,
    ``action_clipped``, ``done``/``terminated``/``truncated`` [N, 1] and ``mode`` [N] (-1 while
    undetermined). Success terminates; ``max_steps`` truncates. ``_reset`` resets only its rows.
    """

    batch_locked = True

    def __init__(self, *, num_envs: int = 1, max_steps: int = 40, action_limit: float = 0.05,
                 goal_radius: float = 0.05, start_noise: float = 0.0, device="cpu", seed: int | None = None):
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        self.max_steps, self.action_limit = int(max_steps), float(action_limit)
        self.goal_radius, self.start_noise = float(goal_radius), float(start_noise)
        self.model = mujoco.MjModel.from_xml_string(reach_xml(num_envs))
        self.data = mujoco.MjData(self.model)
        self.desired, self.steps = np.zeros((num_envs, 2)), np.zeros(num_envs, dtype=np.int64)
        self.mode = np.full(num_envs, -1, dtype=np.int64)  # -1 while undetermined
        self.clipped_count, self.rng = 0, np.random.default_rng(seed)  # running total of clipped actions
        n, dev = (num_envs,), self.device
        flag = dict(shape=n + (1,), dtype=torch.bool, device=dev)
        self.observation_spec = Composite(
            observation=Unbounded(n + (4,), dtype=torch.float32, device=dev),
            success=Unbounded(**flag), action_clipped=Unbounded(**flag),
            mode=Unbounded(n, dtype=torch.int64, device=dev), shape=n, device=dev)
        self.action_spec = Bounded(-self.action_limit, self.action_limit, n + (2,), dtype=torch.float32, device=dev)
        self.reward_spec = Unbounded(n + (1,), dtype=torch.float32, device=dev)
        self.done_spec = Composite(done=Unbounded(**flag), terminated=Unbounded(**flag),
                                   truncated=Unbounded(**flag), shape=n, device=dev)

    def _state(self) -> np.ndarray:
        return np.concatenate([self.data.qpos.reshape(-1, 2), self.data.qvel.reshape(-1, 2)], 1)

    def _output(self, state: np.ndarray, success, clipped, truncated) -> TensorDict:
        col = lambda a: torch.as_tensor(a, dtype=torch.bool, device=self.device).unsqueeze(-1)  # noqa: E731
        return TensorDict({
            "observation": torch.as_tensor(state, dtype=torch.float32, device=self.device),
            "success": col(success), "action_clipped": col(clipped),
            "mode": torch.tensor(self.mode, device=self.device),  # a copy: self.mode changes in place
            "reward": torch.as_tensor(success, dtype=torch.float32, device=self.device).unsqueeze(-1),
            "terminated": col(success), "truncated": col(truncated), "done": col(success | truncated),
        }, batch_size=self.batch_size, device=self.device)

    def _judge(self, xy: np.ndarray, rows=slice(None)) -> np.ndarray:
        """Success per row; fixes the mode of those ``rows`` that commit now."""
        dist = np.linalg.norm(xy[:, None] - GOALS[None], axis=-1)  # [N, 2]
        success = dist.min(1) <= self.goal_radius
        new = np.zeros(len(xy), bool)
        new[rows] = True
        new &= (self.mode < 0) & ((np.abs(xy[:, 0]) >= COMMIT_X) | success)  # committing now
        self.mode[new] = np.where(success, dist.argmin(1), xy[:, 0] > 0)[new]
        return success

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        rows = np.arange(self.batch_size[0])
        if tensordict is not None and "_reset" in tensordict.keys():
            rows = np.nonzero(tensordict.get("_reset").reshape(-1).cpu().numpy())[0]
        self.desired[rows] = self.rng.uniform(-1, 1, (len(rows), 2)) * self.start_noise
        qpos, qvel = self.data.qpos.reshape(-1, 2), self.data.qvel.reshape(-1, 2)
        qpos[rows], qvel[rows] = self.desired[rows], 0.0
        self.data.ctrl[:] = self.desired.reshape(-1)
        mujoco.mj_forward(self.model, self.data)
        self.steps[rows], self.mode[rows] = 0, -1
        state = self._state()
        self._judge(state[:, :2], rows)
        false = np.zeros(self.batch_size[0], dtype=bool)
        return self._output(state, false, false, false).exclude("reward")

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy().astype(np.float64).reshape(-1, 2)
        if not np.isfinite(action).all():
            raise ValueError("reach: the action has non-finite entries")
        applied = np.clip(action, -self.action_limit, self.action_limit)
        clipped = (applied != action).any(1)
        self.clipped_count += int(clipped.sum())
        self.desired += applied
        self.data.ctrl[:] = self.desired.reshape(-1)
        mujoco.mj_step(self.model, self.data, nstep=N_SUBSTEPS)
        self.steps += 1
        state = self._state()
        success = self._judge(state[:, :2])
        return self._output(state, success, clipped, (self.steps >= self.max_steps) & ~success)

    def _set_seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)


def plan(start, goal, *, rng: np.random.Generator, n_steps: int, limit: float, bend: float, noise: float,
         speed) -> np.ndarray:
    """Desired xy [n_steps + 1, 2]: a curve (quadratic Bezier with a random bend, plus a smooth
    lateral wobble of size ``noise``) walked from ``start`` to ``goal`` at a random speed."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    chord = goal - start
    normal = np.array([-chord[1], chord[0]])
    ctrl = (start + goal) / 2 + rng.uniform(-bend, bend) * normal
    s = np.linspace(0, 1, 400)[:, None]
    wobble = sum(rng.uniform(-1, 1) * np.sin(np.pi * k * s) for k in (1, 2, 3)) * noise / np.linalg.norm(chord)
    pts = (1 - s) ** 2 * start + 2 * s * (1 - s) * ctrl + s ** 2 * goal + wobble * normal
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    step = np.full(n_steps, rng.uniform(*speed)) * np.clip(1 + 0.15 * rng.standard_normal(n_steps), 0.6, 1.4)
    ramp = int(rng.integers(2, 6))
    step[:ramp] *= np.linspace(1 / ramp, 1, ramp)
    at = np.minimum(np.concatenate([[0.0], np.cumsum(step)]), arc[-1])  # then hold at the goal
    desired = np.stack([np.interp(at, arc, pts[:, 0]), np.interp(at, arc, pts[:, 1])], 1)
    return start + np.concatenate([[[0.0, 0.0]], np.cumsum(np.clip(np.diff(desired, axis=0), -limit, limit), 0)])


@register_task
class ReachTask(Task):
    """A disc in a plane reaches one of two goals, left or right (2 modes, 2 phases)."""

    name = "reach"
    obs_dim, action_dim = 4, 2
    n_modes, n_phases = 2, 2
    default_settings = {"max_steps": 40, "action_limit": 0.05, "goal_radius": 0.05, "start_noise": 0.0}
    demo_defaults = {"left_prob": 0.5, "noise": 0.03, "bend": 0.3, "speed": [0.02, 0.032]}
    progress_label = "disc y (m): progress from the start to the goals' row"
    max_redraws = 20

    def make_env(self, num_envs: int = 1, device="cpu", seed: int | None = None, first_row: int = 0) -> ReachEnv:
        return ReachEnv(num_envs=num_envs, device=device, seed=seed, **self.settings)

    def demonstrations(self, n_demos: int, seed: int, progress=None, **demo_settings) -> list[dict]:
        cfg = self.check_demo_settings(demo_settings)
        if n_demos < 1 or not 0.0 <= float(cfg["left_prob"]) <= 1.0:
            raise ValueError(f"need n_demos >= 1 and 0 <= left_prob <= 1, got {n_demos}, {cfg['left_prob']}")
        rng = np.random.default_rng(seed)
        n_left = int(round(float(cfg["left_prob"]) * n_demos))
        pending = rng.permutation(np.r_[np.zeros(n_left, int), np.ones(n_demos - n_left, int)])
        demos: list[dict] = []
        for _ in range(self.max_redraws):
            if not len(pending):
                break
            kept, pending = self._replay(pending, rng, cfg)
            demos += kept
            if progress is not None:
                progress.update(len(kept))
        if len(pending):
            raise RuntimeError(f"reach: {len(pending)} demonstrations failed after {self.max_redraws} redraws")
        return demos

    def _replay(self, modes: np.ndarray, rng: np.random.Generator, cfg: dict) -> tuple[list[dict], np.ndarray]:
        env = self.make_env(len(modes), seed=int(rng.integers(2 ** 31)))
        td = env.reset()
        start = td["observation"][:, :2].double().numpy()
        speed = tuple(float(v) for v in cfg["speed"])
        plans = np.stack([plan(start[i], GOALS[m], rng=rng, n_steps=self.max_steps, limit=env.action_limit,
                               bend=float(cfg["bend"]), noise=float(cfg["noise"]), speed=speed)
                          for i, m in enumerate(modes)])
        actions = torch.as_tensor(np.diff(plans, axis=1), dtype=torch.float32)
        n = len(modes)
        obs, length, alive, success = [], np.zeros(n, int), np.ones(n, bool), np.zeros(n, bool)
        for t in range(self.max_steps):  # replayed through the TorchRL env; rows that ended are ignored
            obs.append(td["observation"].numpy())
            td = env.step(td.set("action", actions[:, t]))["next"]
            length += alive
            success |= alive & td["success"].reshape(-1).numpy()
            alive &= ~td["done"].reshape(-1).numpy()
            if not alive.any():
                break
        obs, ok = np.stack(obs, 1), success & (env.mode == modes)
        kept = [{"observation": obs[i, :length[i]], "action": actions[i, :length[i]].numpy(),
                 "phase": self.phase(obs[i, :length[i]]), "mode": int(modes[i])} for i in np.nonzero(ok)[0]]
        return kept, modes[~ok]

    def fingerprint(self) -> str:
        return f"{reach_xml(1)}substeps={N_SUBSTEPS} goals={GOALS.tolist()} commit_x={COMMIT_X}"

    def trajectory(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation)[..., :2]

    def progress(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation)[..., 1]

    def phase(self, observation: np.ndarray) -> np.ndarray:
        return np.searchsorted([PHASE_Y], np.asarray(observation)[..., 1]).astype(np.int64)

    def oracle_concepts(self):
        from corde_rl.concepts.reference import OracleConcepts

        return OracleConcepts((PHASE_Y,), coordinate=1)

    def draw_scene(self, ax) -> None:
        import matplotlib.pyplot as plt

        for (x, y), color in zip(GOALS, ("tab:blue", "tab:orange")):
            ax.add_patch(plt.Circle((x, y), self.settings["goal_radius"], color=color, alpha=0.4, zorder=3))
        ax.plot(0.0, 0.0, "k*", ms=9, zorder=4)
        ax.set(xlim=(-0.45, 0.45), ylim=(-0.08, 0.5), aspect="equal", xlabel="x (m)", ylabel="y (m)")
