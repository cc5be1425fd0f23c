from corde_rl.envs.avoiding import AvoidingEnv
from corde_rl.envs.transforms import make_avoiding_env, normalization, observation_history

__all__ = ["AvoidingEnv", "make_avoiding_env", "normalization", "observation_history"]
