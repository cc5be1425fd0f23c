"""The task layer: every task the library knows, registered by name (``task=`` in the recipes)."""
from corde_rl.tasks.base import NoDemonstrator, Task
from corde_rl.tasks.registry import get_task, register_task, task_names
from corde_rl.tasks import avoiding, metaworld, reach  # noqa: F401  (register avoiding, mt10, mt1, reach)

__all__ = ["NoDemonstrator", "Task", "get_task", "register_task", "task_names"]
