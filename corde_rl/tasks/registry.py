"""Tasks by name: ``register_task`` adds one, ``get_task(name, **env_settings)`` builds it."""
from corde_rl.tasks.base import Task

_TASKS: dict[str, type[Task]] = {}


def register_task(cls: type[Task]) -> type[Task]:
    """Class decorator: makes ``cls`` available as ``task=<cls.name>``."""
    if not (isinstance(cls, type) and issubclass(cls, Task)):
        raise TypeError(f"register_task takes a Task subclass, got {cls!r}")
    _TASKS[cls.name] = cls
    return cls


def task_names() -> list[str]:
    return sorted(_TASKS)


def get_task(name: str, **settings) -> Task:
    if name not in _TASKS:
        raise ValueError(f"task.name='{name}' is not a registered task; known: {task_names()}")
    return _TASKS[name](**settings)
