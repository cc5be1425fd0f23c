"""Batched, seeded evaluation of an actor on any batched TorchRL env through a ``Collector``.

One collector batch holds ``max_steps`` steps of every env; the first episode of each env is
scored (later episodes, begun by the collector's automatic resets, are ignored). What is read:
``("next", "done")``, ``("next", success_key)``, and where the env writes them ``("next", "mode")``,
the boolean ``failure_keys`` and ``("next", "action_clipped")``.
"""
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from torchrl.collectors import Collector
from tqdm.auto import tqdm
from torchrl.envs import TransformedEnv

from corde_rl.envs.transforms import FirstEpisodeDone
from corde_rl.evaluation.clock import POLICY_SECONDS, clocked
from corde_rl.metrics.entropy import mode_histogram, task_entropy


@dataclass(kw_only=True)
class RolloutResult:
    success: np.ndarray  # [E] bool
    lengths: np.ndarray  # [E] steps of the first episode
    observations: list  # E arrays [T_e, n_obs, O]: the history each action was chosen from
    final_observations: np.ndarray  # [E, O]: the observation the first episode ended on
    replans: list  # E bool arrays [T_e]: a new plan was drawn at that step
    seconds: float
    modes: np.ndarray | None = None  # [E] int, -1 where undetermined (envs that write "mode")
    failures: dict = field(default_factory=dict)  # key -> [E] bool at the first episode's end
    clipped_actions: int = 0
    groups: np.ndarray | None = None  # [E] int: each env's sub-task (envs that write the task's group key)
    env_steps: int = 0  # env steps the collection ran (every row, every step collected, past the first episode too)
    policy_seconds: float = 0.0  # the policy's own wall time over them, summed over the processes that ran it
    processes: int = 1  # processes that ran the policy and the simulator side by side

    @classmethod
    def concat(cls, results: list["RolloutResult"]) -> "RolloutResult":
        """The episodes of several results (e.g. blocks of envs run one after another) as one."""
        if len(results) == 1:
            return results[0]
        cat = lambda name: None if getattr(results[0], name) is None else np.concatenate(  # noqa: E731
            [getattr(r, name) for r in results])
        return cls(success=cat("success"), lengths=cat("lengths"), final_observations=cat("final_observations"),
                   observations=[o for r in results for o in r.observations],
                   replans=[p for r in results for p in r.replans], seconds=sum(r.seconds for r in results),
                   modes=cat("modes"), groups=cat("groups"), clipped_actions=sum(r.clipped_actions for r in results),
                   env_steps=sum(r.env_steps for r in results), policy_seconds=sum(r.policy_seconds for r in results),
                   processes=results[0].processes,
                   failures={k: np.concatenate([r.failures[k] for r in results]) for k in results[0].failures})

    def states(self, episode: int) -> np.ndarray:
        """[T_e + 1, O]: the latest observation at every step of ``episode``, then its final one."""
        return np.concatenate([self.observations[episode][:, -1], self.final_observations[episode][None]])

    def throughput(self) -> dict:
        """``env_steps_per_s`` over the collection's wall time (every collected step, an env's later episodes
        and held rows too), ``episode_steps_per_s`` (the scored first episodes' steps only) and ``policy_share``:
        the policy's part of the processes' time (its wall time over ``processes`` x the collection's), the rest
        being the simulator and the loop; none where nothing was timed."""
        if not (self.env_steps and self.seconds > 0):
            return {}
        episode_steps = int(np.asarray(self.lengths).sum())
        return {"env_steps": int(self.env_steps), "env_steps_per_s": self.env_steps / self.seconds,
                "episode_steps": episode_steps, "episode_steps_per_s": episode_steps / self.seconds,
                "policy_seconds": float(self.policy_seconds), "eval_processes": int(self.processes),
                "policy_share": self.policy_seconds / (self.processes * self.seconds)}

    def metrics(self, n_modes: int | None = None, group_names: list[str] | None = None) -> dict:
        """Success, lengths, failure rates, task entropy (with ``n_modes``); with ``group_names`` and
        ``groups`` also ``success_rate_per_task`` and ``success_rate`` as their macro mean."""
        out = {"success_rate": float(self.success.mean()), "n_episodes": int(len(self.success)),
               "mean_episode_length": float(self.lengths.mean()), "clipped_actions": int(self.clipped_actions),
               "eval_seconds": self.seconds} | self.throughput()
        out |= {f"{key}_rate": float(flag.mean()) for key, flag in self.failures.items()}
        if n_modes is not None and self.modes is not None:
            ok = self.modes[self.success]
            out |= {"task_entropy": task_entropy(ok, n_modes), "mode_histogram": mode_histogram(ok, n_modes).tolist()}
        if group_names is not None and self.groups is not None:
            per = {name: float(self.success[self.groups == g].mean()) for g, name in enumerate(group_names)
                   if (self.groups == g).any()}
            out |= {"success_rate_per_task": per, "success_rate": float(np.mean(list(per.values())))}
        return out


def with_primer(env, actor):
    """``env`` with the actor's chunk primer, unless it already carries every key the primer adds."""
    primer = actor.primer(device=env.device)
    carried = set(env.full_state_spec.keys()) | set(env.observation_spec.keys())
    if set(primer.primers.keys()) <= carried:
        return env
    return TransformedEnv(env, primer, auto_unwrap=False)


def first_episode_end(batch) -> tuple[np.ndarray, np.ndarray]:
    """(index of the first episode's last step [N], whether it ended [N]) of a [N, T] batch."""
    done = batch.get(("next", "done")).reshape(*batch.batch_size).cpu().numpy()
    ended = done.any(1)
    return np.where(ended, done.argmax(1), done.shape[1] - 1), ended


def score_first_episodes(batch, success_key="success", failure_keys=(), group_key=None) -> RolloutResult:
    """Scores the first episode of each env in a [N, T] collector batch (``group_key``: each env's sub-task)."""
    if ("next", success_key) not in batch.keys(True):
        raise KeyError(f"the env writes no ('next', '{success_key}'): add it (e.g. a transform) or pass success_key=")
    last, ended = first_episode_end(batch)
    rows = np.arange(len(last))
    at_end = lambda key: batch.get(("next", key)).cpu().numpy()[rows, last]  # noqa: E731
    success = at_end(success_key).reshape(len(rows)).astype(bool) & ended
    failures = {k: at_end(k).reshape(len(rows)).astype(bool) & ended for k in (*failure_keys, "sim_unstable")
                if ("next", k) in batch.keys(True)}  # sim_unstable: episodes a NaN state truncated (SimulatorGuard)
    modes = at_end("mode").reshape(len(rows)) if ("next", "mode") in batch.keys(True) else None
    obs = batch.get("observation").cpu().numpy()
    final = batch.get(("next", "observation")).cpu().numpy()[rows, last][:, -1]
    replan = batch.get("chunk_step").cpu().numpy() == 1  # the actor's position just after a new plan
    clipped = 0
    if ("next", "action_clipped") in batch.keys(True):
        flags = batch.get(("next", "action_clipped")).reshape(*batch.batch_size).cpu().numpy()
        clipped = int(sum(flags[i, : last[i] + 1].sum() for i in rows))
    return RolloutResult(success=success, lengths=last + 1, observations=[obs[i, : last[i] + 1] for i in rows],
                         final_observations=final, replans=[replan[i, : last[i] + 1] for i in rows], seconds=0.0,
                         modes=modes, failures=failures, clipped_actions=clipped,
                         groups=batch.get(group_key)[:, 0].cpu().numpy() if group_key else None)


def evaluate(actor, env, *, max_steps: int, seed: int | None = None, success_key="success", failure_keys=(),
             group_key=None, device=None, on_start=None, steps_per_batch: int = 50,
             skip_finished: bool = False, progress: bool = False) -> RolloutResult:
    """Runs one episode in every env of the batched ``env`` (batch_size [N]) with ``actor`` and scores it.

    ``env`` must carry an ``InitTracker`` and the observation history the policy reads
    (``corde_rl.envs.policy_env``); the actor's chunk primer is added when missing. ``seed`` seeds
    the env and the actor's samplers, so a rerun gives the same episodes. ``on_start()`` is called
    when the collector is built, just before the timed collection (``result.seconds``) begins.
    The collector yields ``steps_per_batch`` steps of every env at a time and stops once every env's
    first episode has ended (or at ``max_steps``); ``group_key``: an env output naming each row's sub-task.
    ``skip_finished``: envs whose first episode has ended get no new plans (``FirstEpisodeDone``): the
    same kind of episodes for less compute, but other random draws than without it. ``progress``: a bar of
    control steps with the episodes ended so far.
    """
    if len(env.batch_size) != 1:
        raise ValueError(f"evaluate needs a batched env with batch_size [N], got {list(env.batch_size)}")
    if max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    actor = clocked(actor, device)
    env = with_primer(env, actor)
    if skip_finished:
        env = TransformedEnv(env, FirstEpisodeDone(), auto_unwrap=False)
    if seed is not None:
        env.set_seed(seed)
        actor.manual_seed(seed)
    n, per = env.batch_size[0], collector_steps(steps_per_batch, max_steps)
    collector = Collector(env, actor, frames_per_batch=n * per, total_frames=n * -(-max_steps // per) * per,
                          device=device or env.device, trust_policy=True)
    if on_start is not None:
        on_start()
    return collect_first_episodes(collector, n, max_steps=max_steps, success_key=success_key, failure_keys=failure_keys,
                                  group_key=group_key, progress=progress)


def collector_steps(steps_per_batch: int, max_steps: int) -> int:
    return max(1, min(int(steps_per_batch), max_steps))


def collect_first_episodes(collector, n: int, *, max_steps: int, success_key="success", failure_keys=(),
                           group_key=None, processes: int = 1, progress: bool = False) -> RolloutResult:
    """Iterates a collector over [n, T] batches until every env's first episode has ended (or ``max_steps``),
    then scores them (``result.seconds``: the collection's wall time; ``env_steps`` and ``policy_seconds``
    from the ``PolicyClock`` entries of ``processes`` processes; ``progress``: a bar of control steps)."""
    start = time.perf_counter()
    batches, ended, steps, policy_seconds = [], torch.zeros(n, dtype=torch.bool), 0, 0.0
    bar = tqdm(total=max_steps, desc=f"rollouts ({n} envs)", unit="step", leave=False, disable=not progress)
    try:
        for batch in collector:
            batches.append(batch)
            steps += batch.numel()
            if POLICY_SECONDS in batch.keys():
                policy_seconds += float(batch.get(POLICY_SECONDS).double().sum())
            ended |= batch.get(("next", "done")).reshape(n, -1).any(1).cpu()
            bar.update(min(batch.shape[1], max_steps - bar.n))
            bar.set_postfix(ended=f"{int(ended.sum())}/{n}", refresh=False)
            if bool(ended.all()) or sum(b.shape[1] for b in batches) >= max_steps:
                break
    finally:
        seconds = time.perf_counter() - start
        bar.close()
        collector.shutdown()
    batch = torch.cat(batches, dim=1)[:, :max_steps]
    result = score_first_episodes(batch, success_key, failure_keys, group_key)
    result.seconds, result.env_steps, result.policy_seconds = seconds, steps, policy_seconds
    result.processes = processes
    return result


def save_rollouts(result: RolloutResult, path, trajectory) -> None:
    """The drawn paths (``trajectory(states) -> [T, 2]``), success and modes of ``result`` as one .npz."""
    paths = [trajectory(result.states(i)) for i in range(len(result.success))]
    lengths = np.array([len(p) for p in paths])
    modes = result.modes if result.modes is not None else np.full(len(paths), -1)
    np.savez_compressed(path, points=np.concatenate(paths), lengths=lengths, success=result.success, modes=modes)


def load_rollouts(path) -> tuple[list, np.ndarray, np.ndarray]:
    """(paths, success, modes) as written by ``save_rollouts``."""
    data = np.load(path)
    paths = np.split(data["points"], np.cumsum(data["lengths"])[:-1])
    return paths, data["success"], data["modes"]
