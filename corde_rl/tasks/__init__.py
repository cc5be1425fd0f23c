"""The task layer: every task the library knows, by name (``task=`` in the recipes); a task's module is
imported when that task is asked for (``corde_rl.tasks.registry``)."""
from corde_rl.tasks.base import NoDemonstrator, Task
from corde_rl.tasks.registry import get_task, register_task, task_module, task_names

__all__ = ["NoDemonstrator", "Task", "get_task", "register_task", "task_module", "task_names"]
