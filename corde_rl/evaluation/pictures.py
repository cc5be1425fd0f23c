"""A rollout result's artefacts for any task: the paths (.npz) and their picture, where the task draws paths."""
from pathlib import Path

from corde_rl.evaluation.rollouts import save_rollouts
from corde_rl.metrics.plots import plot_rollouts


def rollout_paths(task, result) -> list | None:
    """The drawn path of every episode (``task.trajectory`` of its states), or None for tasks without one."""
    paths = [task.trajectory(result.states(i)) for i in range(len(result.success))]
    return None if paths[0] is None else paths


def save_rollout_artefacts(task, result, *, run_dir: Path, title: str, plot: bool = True) -> None:
    """``rollouts.npz`` and (with ``plot``) ``rollouts.png`` in ``run_dir``; nothing for tasks without paths."""
    paths = rollout_paths(task, result)
    if paths is None:
        return
    save_rollouts(result, run_dir / "rollouts.npz", task.trajectory)
    if plot:
        plot_rollouts(task, paths, success=result.success, modes=result.modes, path=run_dir / "rollouts.png", title=title)
