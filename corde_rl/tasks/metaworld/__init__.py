"""Meta-World (``metaworld==3.1.1``) in the task layer: ``task=mt10`` (the MT10 set) and ``task=mt1``
(one env, ``env.env_names=[push-v3]``). Needs the ``metaworld`` package (``pip install corde-rl[metaworld]``)."""
from __future__ import annotations

from typing import ClassVar

from corde_rl.tasks.base import Task
from corde_rl.tasks.metaworld.env import MW_ACTION_DIM, MW_OBS_DIM, MetaWorldEnv
from corde_rl.tasks.registry import register_task

TASK_NAMES = ("mt10", "mt1")  # the tasks this module registers (corde_rl.tasks.registry)

MT10_NAMES = ("reach-v3", "push-v3", "pick-place-v3", "door-open-v3", "drawer-open-v3", "drawer-close-v3",
              "button-press-topdown-v3", "peg-insert-side-v3", "window-open-v3", "window-close-v3")
DEMO_DEFAULTS = {"noise": 0.1, "speed": [0.7, 1.0], "pause_prob": 0.02, "pause_max": 5}


def check_env_names(names: list[str]) -> None:
    """Each name a Meta-World v3 env (checked when the task is made, before any training)."""
    try:
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE as OBSERVABLE
    except ImportError:  # the env itself reports the missing package when it is built
        return
    known = sorted(k.removesuffix("-goal-observable") for k in OBSERVABLE)
    wrong = [n for n in names if n not in known]
    if wrong:
        import difflib

        near = {n: difflib.get_close_matches(n, known, n=1) for n in wrong}
        hint = "; ".join(f"'{n}' is not a Meta-World v3 env" + (f" (did you mean {m[0]}?)" if m else "")
                         for n, m in near.items())
        raise ValueError(f"env.env_names: {hint}; known: {known}")


class MetaWorldTask(Task):
    """Meta-World envs through one batched TorchRL env; the task id is the observation's one-hot tail."""

    action_dim = MW_ACTION_DIM
    demo_defaults: ClassVar[dict] = DEMO_DEFAULTS
    max_envs = 100  # each Sawyer env holds its own MuJoCo model (about 22 MB)
    eval_skip_finished = True  # episodes end at very different steps (50 to 500): no compute for the ended
    group_key = "task_id"  # per-task results: the env's output that names each row's task
    progress_label = "step of the episode"

    def __init__(self, **settings):
        super().__init__(**settings)
        names = [str(n) for n in self.settings["env_names"]]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"env.env_names must list distinct Meta-World envs, got {names}")
        self.settings["env_names"] = names
        check_env_names(names)
        self.task_id_dims = len(names) if len(names) > 1 else 0  # the one-hot tail (none for one env)
        self.obs_dim = MW_OBS_DIM + self.task_id_dims

    @property
    def groups(self) -> list[str]:
        return list(self.settings["env_names"])

    def make_env(self, num_envs: int = 1, device="cpu", seed: int | None = None, first_row: int = 0) -> MetaWorldEnv:
        return MetaWorldEnv(env_names=self.groups, num_envs=num_envs, max_steps=self.max_steps, split="eval",
                            device=device, seed=seed)

    def demonstrations(self, n_demos: int, seed: int, progress=None, **demo_settings) -> list[dict]:
        from corde_rl.tasks.metaworld.demonstrator import demonstrations

        cfg = self.check_demo_settings(demo_settings)
        n_tasks = len(self.groups)
        if n_demos < n_tasks:
            raise ValueError(f"data.n_demos={n_demos} must be at least the number of tasks ({n_tasks})")
        per_task = [n_demos // n_tasks + (t < n_demos % n_tasks) for t in range(n_tasks)]
        demos, self.last_demo_stats = demonstrations(self.groups, per_task=per_task, seed=seed,
                                                     max_steps=self.max_steps, cfg=cfg, progress=progress,
                                                     max_envs=self.max_envs)
        return demos

    demos_replayable = False  # each episode had its own goal variation: not replayable in another env

    def fingerprint(self) -> str:
        import metaworld

        # "labels=task": the demos carry meta/task (balanced task sampling); earlier builds did not
        return f"metaworld {getattr(metaworld, '__version__', '3.1.1')} {self.groups} obs={self.obs_dim} labels=task"


@register_task
class MT10Task(MetaWorldTask):
    """Meta-World's MT10: ten manipulation skills on one Sawyer arm."""

    name, title = "mt10", "Meta-World MT10"
    obs_dim = MW_OBS_DIM + len(MT10_NAMES)
    default_settings: ClassVar[dict] = {"env_names": list(MT10_NAMES), "max_steps": 500}


@register_task
class MT1Task(MetaWorldTask):
    """One Meta-World env (``env.env_names=[<name>]``) over its goal variations."""

    name, title = "mt1", "Meta-World MT1"
    obs_dim = MW_OBS_DIM
    default_settings: ClassVar[dict] = {"env_names": ["reach-v3"], "max_steps": 500}
