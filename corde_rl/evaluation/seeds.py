"""A policy on a task: batched episodes per seed, mean ± std over seeds."""
import gc

import numpy as np
from tqdm.auto import tqdm

from corde_rl.envs.transforms import policy_env
from corde_rl.evaluation.actors import SAMPLING_KEYS, fresh_plan_nfe, make_eval_actor  # noqa: F401 (re-exported)
from corde_rl.evaluation.rollouts import RolloutResult, evaluate

def actor_and_env(policy, task, *, n_episodes: int, seed: int, device="cpu", first_row: int = 0, **sampling):
    """``make_eval_actor(policy, ...)`` at ``sampling`` (``SAMPLING_KEYS``) and ``task``'s env with ``n_episodes``
    parallel episodes, fitted to the policy (``policy_env``)."""
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    actor = make_eval_actor(policy.to(device).eval(), **sampling)
    env = task.make_env(n_episodes, device=device, seed=seed, first_row=first_row)
    return actor, policy_env(env, policy.n_obs_steps)


def block_seed(seed: int, block: int) -> int:
    """The seed of the ``block``-th block of envs of an evaluation seeded ``seed`` (block 0: ``seed``)."""
    return int(seed) if block == 0 else int(np.random.SeedSequence([int(seed), int(block)]).generate_state(1)[0])


def evaluate_policy(policy, task, *, n_episodes: int, seed: int, device="cpu", workers: int = 1,
                    backend: str = "multiprocess", progress: bool = False, **sampling) -> RolloutResult:
    """``n_episodes`` batched episodes of ``policy`` on ``task``'s env (``sampling``: ``SAMPLING_KEYS``),
    in blocks of at most ``task.max_envs`` envs (one after another, each block seeded by ``block_seed``),
    or, with ``workers`` > 1, in that many equal blocks at once, one per worker process
    (``corde_rl.evaluation.parallel``: block b seeded ``block_seed(seed, b)`` all the same); ``progress``: a bar of
    control steps per block."""
    if workers > 1:
        from corde_rl.evaluation.parallel import evaluate_in_workers

        return evaluate_in_workers(policy, task, n_episodes=n_episodes, device=device, backend=backend,
                                   seeds=[block_seed(seed, b) for b in range(workers)], progress=progress, **sampling)
    size = int(task.max_envs or n_episodes)
    results = []
    for block, start in enumerate(range(0, n_episodes, size)):
        s = block_seed(seed, block)
        actor, env = actor_and_env(policy, task, n_episodes=min(size, n_episodes - start), seed=s, device=device,
                                   first_row=start, **sampling)
        results.append(evaluate(actor, env, max_steps=task.max_steps, seed=s, failure_keys=task.failure_keys,
                                group_key=task.group_key, skip_finished=task.eval_skip_finished, progress=progress))
        env.close()
        del env, actor
        gc.collect()  # a block's envs (MuJoCo models) go before the next block's are built
    return RolloutResult.concat(results)


def summarise(per_seed: list[dict], keys=("success_rate", "task_entropy")) -> dict:
    out = {}
    for key in keys:
        if all(key in m for m in per_seed):
            values = np.array([m[key] for m in per_seed], dtype=float)
            out[key], out[f"{key}_std"] = float(values.mean()), float(values.std())
    return out


def summarise_per_task(per_seed: list[dict], names: list[str]) -> dict:
    """``success_rate_per_task`` {task: mean over seeds} and ``success_rate_per_task_std``."""
    values = {n: [m["success_rate_per_task"][n] for m in per_seed if n in m.get("success_rate_per_task", {})]
              for n in names}
    return {"success_rate_per_task": {n: float(np.mean(v)) for n, v in values.items() if v},
            "success_rate_per_task_std": {n: float(np.std(v)) for n, v in values.items() if v}}


def evaluate_over_seeds(policy, task, *, seeds, n_episodes: int, device="cpu", progress: bool = True,
                        workers: int = 1, backend: str = "multiprocess",
                        **sampling) -> tuple[dict, list[dict], list[RolloutResult]]:
    """Every seed in ``seeds``: (summary with the sampling actually used, per-seed metrics, results)."""
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds is empty: give at least one evaluation seed")
    per_seed, results = [], []
    nfe = fresh_plan_nfe(policy, sampling.get("nfe"), fresh_start=sampling.get("fresh_start"),
                         refine_start=sampling.get("refine_start"), fresh_nfe=sampling.get("fresh_nfe"))
    for seed in tqdm(seeds, desc=f"eval nfe={nfe}", mininterval=2.0, disable=not progress):
        res = evaluate_policy(policy, task, n_episodes=n_episodes, seed=seed, device=device, workers=workers,
                              backend=backend, progress=progress, **sampling)
        per_seed.append(res.metrics(task.n_modes, task.groups) | {"seed": seed})
        results.append(res)
    n_action_steps = int(sampling.get("n_action_steps") or policy.n_action_steps)
    summary = summarise(per_seed, ("success_rate", "task_entropy", "mean_episode_length", "eval_seconds",
                                   "env_steps_per_s", "episode_steps_per_s", "policy_share") + tuple(f"{k}_rate" for k in task.failure_keys))
    if task.groups is not None:
        summary |= summarise_per_task(per_seed, task.groups)
    summary |= {"nfe": nfe, "warm_nfe": sampling.get("nfe"), "sampler": sampling.get("sampler", "ancestral"), "warm_start": sampling.get("warm_start"),
                "fresh_start": sampling.get("fresh_start"), "refine_start": sampling.get("refine_start"),
                "noise_persistence": sampling.get("noise_persistence"), "n_action_steps": n_action_steps,
                "n_episodes": int(n_episodes), "seeds": seeds, "eval_workers": int(workers),
                "clipped_actions": int(sum(m["clipped_actions"] for m in per_seed))}
    return summary, per_seed, results
