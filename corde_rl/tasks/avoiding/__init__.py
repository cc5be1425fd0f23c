from corde_rl.tasks.avoiding.env import AvoidingEnv
from corde_rl.tasks.avoiding.task import Avoiding

__all__ = ["Avoiding", "AvoidingEnv"]
