"""Demonstrations replayed in their task's env: success and mode per episode, and the dataset's stats."""
import numpy as np
import torch

from corde_rl.data.dataset import episode_bounds
from corde_rl.metrics.entropy import task_entropy


@torch.no_grad()
def replay_actions(task, dataset) -> tuple[np.ndarray, np.ndarray | None]:
    """Every episode's recorded actions in a fresh env (all at once): (success [E], mode when it ended [E], -1 for one that never did, or None)."""
    starts, ends = episode_bounds(dataset["episode"].numpy())
    actions = dataset["action"]
    env = task.make_env(len(starts))
    td = env.reset()
    success = np.zeros(len(starts), dtype=bool)
    done = np.zeros(len(starts), dtype=bool)
    modes = np.full(len(starts), -1) if "mode" in env.observation_spec.keys() else None
    for t in range(int((ends - starts).max())):
        td.set("action", actions[np.minimum(starts + t, ends - 1)].to(env.device))
        out = env.step(td).get("next")
        now = out.get("done").reshape(-1).cpu().numpy() & ~done
        success |= out.get("success").reshape(-1).cpu().numpy() & ~done
        if modes is not None:
            modes[now] = out.get("mode").reshape(-1).cpu().numpy()[now]
        done |= now
        td = out
    return success, modes


def replay_demos(task, dataset, replay: bool = True) -> dict:
    """Stats of a demo dataset, its episodes replayed in ``task``'s env (the replay is skipped with
    ``replay=False`` or when the env draws random starts: an episode cannot be replayed from another start)."""
    starts, ends = episode_bounds(dataset["episode"].numpy())
    lengths = ends - starts
    if not (replay and task.demos_replayable):
        return {"n_demos": int(len(starts)), "n_steps": int(dataset.batch_size[0]), "demo_replayed": False,
                "demo_length_min": int(lengths.min()), "demo_length_max": int(lengths.max()),
                "demo_length_mean": float(lengths.mean())}
    success, modes = replay_actions(task, dataset)
    stats = {"n_demos": int(len(starts)), "n_steps": int(dataset.batch_size[0]),
             "demo_success_rate": float(success.mean()), "demo_length_min": int(lengths.min()),
             "demo_length_max": int(lengths.max()), "demo_length_mean": float(lengths.mean())}
    if modes is not None and task.n_modes is not None:
        stats |= {"modes_present": int(len(set(modes[success].tolist()) - {-1})),
                  "demo_mode_entropy": task_entropy(modes[success], task.n_modes)}
        if ("meta", "mode") in dataset.keys(True):
            labels = dataset["meta", "mode"].numpy()[starts]
            stats["demo_mode_matches_label"] = float((modes == labels).mean())
    return stats
