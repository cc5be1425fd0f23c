"""Tasks by name: ``get_task(name, **env_settings)`` builds one. A task module declares its names in a
top-level ``TASK_NAMES = (...)``, read from its source, so a task's module (and its simulator) is imported
only when that task is asked for, and no task's artefacts depend on which other tasks exist.
``register_task`` adds a task defined elsewhere (a user's own)."""
from __future__ import annotations

import ast
import functools
import importlib
from pathlib import Path

from corde_rl.tasks.base import Task

_TASKS: dict[str, type[Task]] = {}


def register_task(cls: type[Task]) -> type[Task]:
    """Class decorator: makes ``cls`` available as ``task=<cls.name>``."""
    if not (isinstance(cls, type) and issubclass(cls, Task)):
        raise TypeError(f"register_task takes a Task subclass, got {cls!r}")
    _TASKS[cls.name] = cls
    return cls


@functools.lru_cache(maxsize=None)
def declared_tasks() -> dict[str, str]:
    """{task name: the module that defines it}, from the ``TASK_NAMES`` of the modules under corde_rl/tasks."""
    root = Path(__file__).parent
    out: dict[str, str] = {}
    for path in sorted(root.rglob("*.py")):
        for node in ast.parse(path.read_text(), filename=str(path)).body:
            if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "TASK_NAMES" for t in node.targets):
                parts = path.relative_to(root).with_suffix("").parts
                module = ".".join(("corde_rl", "tasks") + (parts[:-1] if parts[-1] == "__init__" else parts))
                out |= {name: module for name in ast.literal_eval(node.value)}
    return out


def task_names() -> list[str]:
    return sorted(set(_TASKS) | set(declared_tasks()))


def get_task(name: str, **settings) -> Task:
    if name not in _TASKS and name in declared_tasks():
        importlib.import_module(declared_tasks()[name])
    if name not in _TASKS:
        raise ValueError(f"task.name='{name}' is not a registered task; known: {task_names()}")
    return _TASKS[name](**settings)


def task_module(name: str) -> str | None:
    """The module that defines task ``name`` (None: unknown)."""
    if name in _TASKS:
        return _TASKS[name].__module__
    return declared_tasks().get(name)
