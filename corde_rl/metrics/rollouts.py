"""Batched, seeded evaluation on Avoiding through a TorchRL ``Collector``.

One collector batch holds ``max_steps`` steps of every env; the first episode of each
env is scored (later episodes, begun by the collector's automatic resets, are ignored).
"""
import time
from dataclasses import dataclass

import numpy as np
from torchrl.collectors import Collector

from corde_envs.avoiding import MAX_STEPS, N_MODES
from corde_rl.envs.transforms import make_avoiding_env
from corde_rl.metrics.entropy import mode_histogram, task_entropy
from corde_rl.policies.chunked import ChunkedActor, chunk_primer


@dataclass
class RolloutResult:
    success: np.ndarray  # [E] bool
    collision: np.ndarray  # [E] bool
    modes: np.ndarray  # [E] int, -1 where undetermined
    lengths: np.ndarray  # [E] steps of the first episode
    paths: list  # E arrays [T_e, 2] of end-effector xy
    clipped_actions: int
    seconds: float
    observations: list | None = None  # E arrays [T_e, n_obs, O]: the history each action was chosen from
    replans: list | None = None  # E bool arrays [T_e]: a new plan was drawn at that step

    def metrics(self) -> dict:
        ok = self.modes[self.success]
        return {
            "success_rate": float(self.success.mean()),
            "task_entropy": task_entropy(ok, N_MODES),
            "collision_rate": float(self.collision.mean()),
            "n_episodes": int(len(self.success)),
            "mean_episode_length": float(self.lengths.mean()),
            "clipped_actions": int(self.clipped_actions),
            "mode_histogram": mode_histogram(ok, N_MODES).tolist(),
            "eval_seconds": self.seconds,
        }


def first_episodes(batch) -> tuple[np.ndarray, ...]:
    """Scores the first episode of each env in a [N, T] collector batch."""
    done = batch.get(("next", "done")).squeeze(-1).cpu().numpy()
    n, horizon = done.shape
    ended = done.any(1)
    first = np.where(ended, done.argmax(1), horizon - 1)
    rows = np.arange(n)
    pick = lambda key: batch.get(("next", key)).cpu().numpy()[rows, first]  # noqa: E731
    success = pick("success").squeeze(-1) & ended
    collision = pick("collision").squeeze(-1) & ended
    modes = pick("mode")
    xy = batch.get(("next", "observation"))[..., -1, 2:4].cpu().numpy()
    start = batch.get("observation")[:, 0, -1, 2:4].cpu().numpy()
    paths = [np.concatenate([start[i:i + 1], xy[i, : first[i] + 1]]) for i in range(n)]
    return success, collision, modes, first + 1, paths


def first_episode_inputs(batch) -> tuple[list, list]:
    """Per env, over its first episode: the observation histories and the steps that replanned."""
    done = batch.get(("next", "done")).squeeze(-1).cpu().numpy()
    first = np.where(done.any(1), done.argmax(1), done.shape[1] - 1)
    obs = batch.get("observation").cpu().numpy()
    replan = (batch.get("chunk_step").cpu().numpy() == 1)  # the actor's position after a fresh plan
    return [obs[i, : first[i] + 1] for i in range(len(first))], [replan[i, : first[i] + 1] for i in range(len(first))]


def evaluate_avoiding(predict_chunk, n_obs_steps: int, n_action_steps: int, horizon: int, action_dim: int = 2,
                      n_episodes: int = 480, seed: int = 0, max_steps: int = MAX_STEPS, warm_start: bool = False,
                      device="cpu") -> RolloutResult:
    """Runs ``n_episodes`` batched episodes of ``predict_chunk(obs history, warm chunk or None)``."""
    env = make_avoiding_env(n_episodes, n_obs_steps, device=device, seed=seed, max_steps=max_steps)
    env.append_transform(chunk_primer(horizon, action_dim, device=device))
    env.set_seed(seed)
    actor = ChunkedActor(predict_chunk, n_action_steps, warm_start=warm_start)
    collector = Collector(env, actor, frames_per_batch=n_episodes * max_steps, total_frames=n_episodes * max_steps,
                          device=device, trust_policy=True)
    start = time.perf_counter()
    batch = next(iter(collector))
    seconds = time.perf_counter() - start
    collector.shutdown()
    success, collision, modes, lengths, paths = first_episodes(batch)
    observations, replans = first_episode_inputs(batch)
    clipped = env.base_env.clipped_count
    return RolloutResult(success, collision, modes, lengths, paths, clipped, seconds, observations, replans)


def save_rollouts(result: RolloutResult, path) -> None:
    """The end-effector paths, success and modes of ``result`` as one .npz (paths concatenated)."""
    lengths = np.array([len(p) for p in result.paths])
    np.savez_compressed(path, points=np.concatenate(result.paths), lengths=lengths, success=result.success,
                        modes=result.modes)


def load_rollouts(path) -> tuple[list, np.ndarray, np.ndarray]:
    """(paths, success, modes) as written by ``save_rollouts``."""
    data = np.load(path)
    paths = np.split(data["points"], np.cumsum(data["lengths"])[:-1])
    return paths, data["success"], data["modes"]
