"""The task layer's contract: what corde_rl knows of a task, and nothing else does.

A ``Task`` names its observation and action sizes, builds its natively batched TorchRL env,
optionally generates scripted demonstrations, and defines its behaviour modes, analysis-only
phases and picture hooks. Everything outside ``corde_rl.tasks`` reaches a task through this
interface (``get_task(name, **env_settings)``), never by name.

Env contract (what generic evaluation reads): the env is batched (``batch_size [N]``), writes
``observation`` [N, obs_dim], ``done`` / ``terminated`` / ``truncated`` and ``success`` [N, 1]
(bool); optionally ``mode`` [N] (int64, -1 while undetermined) and the boolean flags named in
``failure_keys`` (for example ``collision``) and ``action_clipped``.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from typing import ClassVar

import numpy as np
from tensordict import TensorDict
from torchrl.envs import EnvBase


class NoDemonstrator(RuntimeError):
    """The task has no scripted demonstrator (bring demonstrations of your own)."""


class Task(ABC):
    """Subclasses set the class attributes and implement ``make_env`` (and, to be distilled from
    scripted demonstrations, ``demonstrations``)."""

    name: ClassVar[str]
    obs_dim: ClassVar[int]
    action_dim: ClassVar[int]
    n_modes: ClassVar[int | None] = None  # behaviour modes an episode can show (task entropy); None: none
    n_phases: ClassVar[int | None] = None  # analysis-only stage labels (``phase``); None: none
    failure_keys: ClassVar[tuple[str, ...]] = ()  # boolean env outputs reported as failure rates
    default_settings: ClassVar[dict] = {}  # env settings (the config's env.*) and their defaults
    demo_defaults: ClassVar[dict] = {}  # demonstrator settings (the config's task.demo.*) and their defaults
    title: ClassVar[str] = ""  # the name in reports (default: ``name``)
    paper_figures: ClassVar[dict] = {}  # method -> (success, task entropy) as the CoRDE paper prints them
    max_envs: ClassVar[int | None] = None  # evaluation runs blocks of at most this many envs (memory); None: all at once
    eval_skip_finished: ClassVar[bool] = False  # evaluation plans no more for envs whose scored episode ended
    group_key: ClassVar[str | None] = None  # an env output [N] (int64) naming each row's sub-task, if any
    task_id_dims: int = 0  # the observation's last dims that hold the task id (a one-hot); 0: none
    last_demo_stats: dict = {}  # what ``demonstrations`` reports beside the episodes (e.g. success before filtering)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if not cls.__dict__.get("title"):
            cls.title = getattr(cls, "name", cls.__name__)

    zero_settings: ClassVar[tuple[str, ...]] = ("start_noise",)  # number settings that may be 0 (others: > 0)

    def __init__(self, **settings):
        unknown = sorted(set(settings) - set(self.default_settings))
        if unknown:
            raise ValueError(f"env.{unknown[0]} is not a setting of task '{self.name}'; "
                             f"its settings are {sorted(self.default_settings)}")
        self.settings = {**self.default_settings, **{k: self.check_setting(k, v) for k, v in settings.items()}}

    def check_setting(self, name: str, value):
        """``value`` for ``env.<name>``, checked against the kind of its default: an integer >= 1, a finite
        number > 0 (>= 0 for ``zero_settings``), a bool, or a non-empty list of the default's items' kind."""
        default = self.default_settings[name]
        where = f"env.{name}={value!r} (task '{self.name}')"
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ValueError(f"{where}: must be true or false")
        elif isinstance(default, int):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{where}: must be an integer >= 1")
        elif isinstance(default, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
                raise ValueError(f"{where}: must be a finite number")
            low_ok = value >= 0 if name in self.zero_settings else value > 0
            if not low_ok:
                raise ValueError(f"{where}: must be {'>= 0' if name in self.zero_settings else '> 0'}")
            value = float(value)
        elif isinstance(default, (list, tuple)):
            if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or not value:
                raise ValueError(f"{where}: must be a non-empty list, e.g. env.{name}=[{value}]"
                                 if isinstance(value, str) else f"{where}: must be a non-empty list")
            kinds = {type(x) for x in default}
            if kinds and not all(type(x) in kinds for x in value):
                raise ValueError(f"{where}: items must be {' or '.join(sorted(k.__name__ for k in kinds))}")
            value = list(value)
        return value

    @property
    def max_steps(self) -> int:
        """Steps after which an episode is truncated (what evaluation budgets per episode)."""
        return int(self.settings["max_steps"])

    @property
    def groups(self) -> list[str] | None:
        """The sub-tasks' names (index = the ``group_key`` value), or None for a single task."""
        return None

    @property
    def demos_replayable(self) -> bool:
        """Whether a recorded episode replays in a fresh env (not when each episode had its own start)."""
        return float(self.settings.get("start_noise", 0.0)) == 0.0

    @abstractmethod
    def make_env(self, num_envs: int = 1, device="cpu", seed: int | None = None, first_row: int = 0) -> EnvBase:
        """The batched TorchRL env with this task's settings (no policy transforms). ``first_row``: the index of
        its first row among all the episodes of an evaluation run in blocks (a task whose episodes enumerate
        fixed starts, as LIBERO's, continues the enumeration there; others ignore it)."""

    def read_hdf5(self, path: Path, obs_keys: list[str] | None) -> TensorDict:
        """A user's demonstration file as a step dataset (robomimic's layout, ``corde_rl.data.hdf5``)."""
        from corde_rl.data.hdf5 import read_hdf5

        if Path(path).is_dir():
            raise ValueError(f"data.hdf5={path} is a folder; task '{self.name}' reads one HDF5 file")
        return read_hdf5(path, obs_keys=obs_keys)

    def write_hdf5(self, dataset: TensorDict, path: Path) -> list[Path]:
        """The demonstrations as HDF5 in the layout ``read_hdf5`` reads back; the files written."""
        from corde_rl.data.hdf5 import write_hdf5

        return [write_hdf5(dataset, path, env_args={"task": self.name, "env": self.settings})]

    def demonstrations(self, n_demos: int, seed: int, progress=None, **demo_settings) -> list[dict]:
        """Scripted demonstrations: dicts with ``observation`` [T, O], ``action`` [T, A] and optional
        labels ``phase`` [T] and ``mode`` (int), kept for analysis only. Only successes are returned."""
        raise NoDemonstrator(f"task '{self.name}' has no scripted demonstrator")

    def check_demo_settings(self, demo_settings: dict) -> dict:
        unknown = sorted(set(demo_settings) - set(self.demo_defaults))
        if unknown:
            raise ValueError(f"task.demo.{unknown[0]} is not a demonstrator setting of task '{self.name}'; "
                             f"its settings are {sorted(self.demo_defaults)}")
        return {**self.demo_defaults, **demo_settings}

    def fingerprint(self) -> str:
        """Text that changes when the task's dynamics change (its scene): part of every cache key."""
        return self.name

    # analysis and pictures (hooks; the defaults do without)
    def trajectory(self, observation: np.ndarray) -> np.ndarray | None:
        """[T, obs_dim] raw observations -> [T, 2] points to draw (None: no path pictures)."""
        return None

    def progress(self, observation: np.ndarray) -> np.ndarray:
        """[T, obs_dim] -> [T] progress through the task (the x axis of expert-usage plots); default: the step."""
        return np.arange(len(observation), dtype=float)

    progress_label: ClassVar[str] = "step of the episode"

    def phase(self, observation: np.ndarray) -> np.ndarray | None:
        """[T, obs_dim] -> [T] the demonstrator's stage of each step (analysis only), or None."""
        return None

    def oracle_concepts(self):
        """A concept encoder that returns the true phase (an upper reference), or None."""
        return None

    def draw_scene(self, ax) -> None:
        """Draws the task's static scene under trajectory pictures."""
