"""Evaluation of any corde_rl actor on any batched TorchRL env (a task's or the user's own)."""
from corde_rl.evaluation.rollouts import RolloutResult, evaluate, load_rollouts, save_rollouts, score_first_episodes
from corde_rl.evaluation.seeds import evaluate_over_seeds, evaluate_policy, summarise

__all__ = ["RolloutResult", "evaluate", "evaluate_over_seeds", "evaluate_policy", "load_rollouts", "save_rollouts",
           "score_first_episodes", "summarise"]
