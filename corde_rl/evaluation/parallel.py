"""Evaluation in worker processes through TorchRL's ``MultiSyncCollector`` (or ``RayCollector``).

The episodes of one evaluation are split into ``workers`` equal blocks. Worker b builds its block's
natively batched env and its own actor, both seeded ``block_seed(seed, b)``, exactly as
``evaluate_policy`` seeds the blocks it runs one after another, so the same blocks give the same
episodes either way; the collector concatenates the workers' [n, T] batches into one [N, T] batch
that ``collect_first_episodes`` scores as in the one-process path. Each worker runs the policy on its
own block (its own torch thread), so the simulator and the policy both run in parallel.
"""
from __future__ import annotations

from functools import partial

from torchrl.collectors import MultiSyncCollector
from torchrl.envs import TransformedEnv

from corde_rl.envs.transforms import FirstEpisodeDone, policy_env
from corde_rl.evaluation.actors import make_eval_actor
from corde_rl.evaluation.clock import PolicyClock
from corde_rl.evaluation.rollouts import RolloutResult, collect_first_episodes, collector_steps, with_primer


def split(n_episodes: int, workers: int) -> list[int]:
    """Equal blocks (the collector's workers share one batch size): ``workers`` must divide ``n_episodes``."""
    if workers < 1:
        raise ValueError(f"eval.workers must be >= 1, got {workers}")
    if n_episodes % workers:
        raise ValueError(f"eval.workers={workers} must divide eval.n_episodes={n_episodes} (equal blocks per worker)")
    return [n_episodes // workers] * workers


def block_actor(policy, sampling: dict, seed: int):
    """A worker's actor (built in the worker process), seeded like its block, its calls timed (``PolicyClock``)."""
    return PolicyClock(make_eval_actor(policy, seed=seed, **sampling))


def block_env(task, policy, *, sampling: dict, n_envs: int, seed: int, device: str, first_row: int = 0):
    """A worker's env: ``n_envs`` rows of ``task`` (from episode ``first_row`` of the evaluation) fitted to the
    policy, seeded ``seed`` (as ``evaluate`` does)."""
    env = policy_env(task.make_env(n_envs, device=device, seed=seed, first_row=first_row), policy.n_obs_steps)
    env = with_primer(env, block_actor(policy, sampling, seed))
    if task.eval_skip_finished:
        env = TransformedEnv(env, FirstEpisodeDone(), auto_unwrap=False)
    env.set_seed(seed)
    return env


BACKENDS = ("multiprocess", "ray")


class _Flattened:
    """A collector whose [workers, n, T] batches are read as [workers * n, T] (RayCollector stacks them)."""

    def __init__(self, collector):
        self.collector = collector

    def __iter__(self):
        for batch in self.collector:
            yield batch.reshape(-1, batch.shape[-1]) if batch.ndim == 3 else batch

    def shutdown(self):
        self.collector.shutdown()


def evaluate_in_workers(policy, task, *, n_episodes: int, seeds: list[int], device="cpu", steps_per_batch: int = 50,
                        backend: str = "multiprocess", progress: bool = False, **sampling) -> RolloutResult:
    """``n_episodes`` episodes in ``len(seeds)`` workers, worker b's block seeded ``seeds[b]``: processes of this
    machine (``multiprocess``: ``MultiSyncCollector``) or Ray actors (``ray``: ``RayCollector``, a local Ray
    instance unless one is running; across machines start Ray's cluster and it places them)."""
    if backend not in BACKENDS:
        raise ValueError(f"eval.backend must be one of {BACKENDS}, got '{backend}'")
    sizes = split(n_episodes, len(seeds))
    policy = policy.to("cpu").eval() if str(device) == "cpu" else policy.eval()
    starts = [sum(sizes[:b]) for b in range(len(sizes))]
    envs = [partial(block_env, task, policy, sampling=sampling, n_envs=n, seed=int(s), device=str(device),
                    first_row=start) for n, s, start in zip(sizes, seeds, starts)]
    actors = [partial(block_actor, policy, sampling, int(s)) for s in seeds]
    per = collector_steps(steps_per_batch, task.max_steps)
    frames = dict(frames_per_batch=n_episodes * per, total_frames=n_episodes * -(-task.max_steps // per) * per)
    if backend == "ray":
        from torchrl.collectors import Collector
        from torchrl.collectors.distributed import RayCollector

        collector = _Flattened(RayCollector(envs, policy_factory=actors, num_collectors=len(seeds), sync=True,
                                            collector_class=Collector, collector_kwargs={"trust_policy": True},
                                            ray_init_config={"num_cpus": len(seeds), "include_dashboard": False,
                                                             "log_to_driver": False}, **frames))
    else:
        collector = MultiSyncCollector(envs, policy_factory=actors, cat_results=0, trust_policy=True, device=device,
                                       num_sub_threads=1, **frames)
    return collect_first_episodes(collector, n_episodes, max_steps=task.max_steps, failure_keys=task.failure_keys,
                                  group_key=task.group_key, processes=len(seeds), progress=progress)
