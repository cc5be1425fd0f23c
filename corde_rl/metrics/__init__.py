from corde_rl.metrics.entropy import mode_histogram, task_entropy

__all__ = ["mode_histogram", "task_entropy"]
