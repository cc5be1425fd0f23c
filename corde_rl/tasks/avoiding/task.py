"""D3IL's Avoiding as a corde_rl task: the env, the scripted demonstrator, modes, phases, the field."""
import numpy as np

from corde_envs.avoiding import (ACTION_LIMIT, FINISH_Y, MAX_STEPS, N_MODES, OBSTACLES, START_XY,
                                 AvoidingDemonstrator, DemoConfig)
from corde_envs.avoiding.demonstrator import N_PHASES, phase_of_y
from corde_envs.avoiding.geometry import LAYER_Y
from corde_envs.avoiding.model import avoiding_xml
from corde_rl.tasks.base import Task
from corde_rl.tasks.registry import register_task

TASK_NAMES = ("avoiding",)  # the tasks this module registers (corde_rl.tasks.registry)

Y = 3  # observation = (previous desired xy, end-effector xy): the end effector's y


@register_task
class Avoiding(Task):
    """A planar rod passes three rows of cylinders to a finish line (24 modes, 4 phases)."""

    name = "avoiding"
    obs_dim, action_dim = 4, 2
    n_modes, n_phases = N_MODES, N_PHASES
    failure_keys = ("collision",)
    default_settings = {"max_steps": MAX_STEPS, "action_limit": ACTION_LIMIT, "start_noise": 0.0}
    demo_defaults = {"mode_probs": None}
    progress_label = "end-effector y (m): progress from the start to the finish line"
    title = "Avoiding"
    # the paper's Avoiding table (its hardware, human D3IL data): not ours
    paper_figures = {"diffusion_policy": (0.62, 0.72), "vdd": (0.93, 0.78), "corde": (0.97, 0.87)}

    def make_env(self, num_envs: int = 1, device="cpu", seed: int | None = None, first_row: int = 0):
        from corde_rl.tasks.avoiding.env import AvoidingEnv

        return AvoidingEnv(num_envs=num_envs, device=device, seed=seed, **self.settings)

    def demonstrations(self, n_demos: int, seed: int, progress=None, **demo_settings) -> list[dict]:
        settings = self.check_demo_settings(demo_settings)
        probs = settings["mode_probs"]
        cfg = DemoConfig(n_demos=int(n_demos), seed=int(seed), mode_probs=None if probs is None else list(probs))
        return AvoidingDemonstrator(cfg).generate(progress=progress)

    def fingerprint(self) -> str:
        return avoiding_xml()  # the scene (physics, geometry): demos replayed in another scene are stale

    def trajectory(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation)[..., 2:4]

    def progress(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation)[..., Y]

    def phase(self, observation: np.ndarray) -> np.ndarray:
        return phase_of_y(np.asarray(observation)[..., Y])

    def oracle_concepts(self):
        from corde_rl.concepts.reference import OracleConcepts

        return OracleConcepts(LAYER_Y, coordinate=Y)

    def draw_scene(self, ax) -> None:
        import matplotlib.pyplot as plt

        for x, y, r in OBSTACLES:
            ax.add_patch(plt.Circle((x, y), r, color="0.35", zorder=3))
        ax.axhline(FINISH_Y, color="green", lw=1, ls="--")
        ax.plot(*START_XY, "k*", ms=9, zorder=4)
        ax.set_xlim(0.2, 0.8)
        ax.set_ylim(-0.32, 0.42)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
