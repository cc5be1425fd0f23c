"""TorchRL transforms that make any env fit corde_rl's policies (the tasks' own envs live in corde_rl.tasks)."""
from corde_rl.envs.transforms import normalization, observation_history, policy_env

__all__ = ["normalization", "observation_history", "policy_env"]
