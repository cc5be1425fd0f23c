"""Demonstrations from Meta-World's own scripted policies (``metaworld.policies``), made human-like.

Per episode: a speed factor scales the policy's position command (a slower or faster operator),
Gaussian noise perturbs every action, and short pauses (hold still, keep the grip) start at
random steps. Episodes run in the ``demos`` split of the env (variations never used for
evaluation); only those Meta-World scores a success are kept, cut at the success step.
"""
from __future__ import annotations

import warnings

import numpy as np
import torch

from corde_rl.tasks.metaworld.env import MetaWorldEnv

NAME_FIXES = {"PegInsertSide": "PegInsertionSide"}  # env name -> policy class name, where they differ


def scripted_policy(env_name: str):
    """Meta-World's scripted policy for ``env_name`` (e.g. ``pick-place-v3`` -> SawyerPickPlaceV3Policy)."""
    import metaworld.policies as policies

    stem = "".join(w.capitalize() for w in env_name.removesuffix("-v3").split("-"))
    cls = f"Sawyer{NAME_FIXES.get(stem, stem)}V3Policy"
    if not hasattr(policies, cls):
        raise ValueError(f"no scripted Meta-World policy {cls} for '{env_name}'")
    return getattr(policies, cls)()


def perturb(action: np.ndarray, *, rng: np.random.Generator, speed: np.ndarray, noise: float,
            pausing: np.ndarray) -> np.ndarray:
    """The operator's version of the policies' actions [N, 4]: position scaled by ``speed`` [N],
    N(0, noise) added, position held still in the ``pausing`` rows (the grip kept); clipped to [-1, 1]."""
    out = action.copy()
    out[:, :3] *= speed[:, None]
    out += rng.normal(0.0, noise, out.shape)
    out[pausing, :3] = 0.0
    return np.clip(out, -1.0, 1.0)


def run_episodes(env: MetaWorldEnv, rng: np.random.Generator, cfg: dict) -> list[dict]:
    """One episode in every row of ``env``: dicts with observation, action, task, success."""
    n = env.batch_size[0]
    policies = {name: scripted_policy(name) for name in env.env_names}
    td = env.reset()
    speed = rng.uniform(*cfg["speed"], size=n)
    pause_left = np.zeros(n, dtype=int)
    obs, acts = [], []
    alive, success, length = np.ones(n, bool), np.zeros(n, bool), np.zeros(n, int)
    for _ in range(env.max_steps):
        start = (pause_left == 0) & (rng.random(n) < cfg["pause_prob"])
        pause_left[start] = rng.integers(1, int(cfg["pause_max"]) + 1, size=int(start.sum()))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            raw = np.stack([policies[env.env_names[t]].get_action(o) for t, o in zip(env.task_id, env._obs)])
        action = perturb(raw, rng=rng, speed=speed, noise=float(cfg["noise"]), pausing=pause_left > 0)
        pause_left = np.maximum(pause_left - 1, 0)
        obs.append(td["observation"].numpy())
        acts.append(action.astype(np.float32))
        td = env.step(td.set("action", torch.as_tensor(action, dtype=torch.float32)))["next"]
        length += alive
        success |= alive & td["success"].reshape(-1).numpy()
        alive &= ~td["done"].reshape(-1).numpy()
        if not alive.any():
            break
    obs, acts = np.stack(obs, 1), np.stack(acts, 1)
    return [{"observation": obs[i, :length[i]], "action": acts[i, :length[i]], "task": int(env.task_id[i]),
             "success": bool(success[i])} for i in range(n)]


def demonstrations(env_names: list[str], *, per_task: list[int], seed: int, max_steps: int, cfg: dict,
                   progress=None, max_rounds: int = 100, max_envs: int = 100) -> tuple[list[dict], dict]:
    """``per_task[t]`` successful episodes of task t: (demos, per-task success before filtering).
    Rounds of one episode in each of (at most ``max_envs``) envs, the tasks in turn, until every
    task has its share; the success rates count every episode tried."""
    rng = np.random.default_rng([seed, 7])
    n_envs = len(env_names) * max(1, min(max(per_task), max_envs // len(env_names)))
    env = MetaWorldEnv(env_names=env_names, num_envs=n_envs, max_steps=max_steps, split="demos", seed=seed)
    kept = {t: [] for t in range(len(env_names))}
    tried, won = np.zeros(len(env_names), int), np.zeros(len(env_names), int)
    for round_ in range(max_rounds):
        for ep in run_episodes(env, rng, cfg):
            t = ep["task"]
            tried[t] += 1
            won[t] += ep["success"]
            if ep["success"] and len(kept[t]) < per_task[t]:
                kept[t].append({"observation": ep["observation"], "action": ep["action"], "task": t})
                if progress is not None:
                    progress.update(1)
        if all(len(v) >= per_task[t] for t, v in kept.items()):
            break
        hopeless = [env_names[t] for t in range(len(env_names)) if round_ >= 2 and won[t] == 0]
        if hopeless:
            raise RuntimeError(f"metaworld: the scripted policy never succeeded on {hopeless} in {int(tried.min())} "
                               f"episodes of at most env.max_steps={max_steps} steps (too short?)")
    short = [env_names[t] for t, v in kept.items() if len(v) < per_task[t]]
    if short:
        raise RuntimeError(f"metaworld: too few successful demonstrations of {short} after {max_rounds} rounds")
    stats = {"demo_success_before_filter": {name: float(won[t] / tried[t]) for t, name in enumerate(env_names)},
             "demo_episodes_tried": {name: int(tried[t]) for t, name in enumerate(env_names)}}
    return [d for t in range(len(env_names)) for d in kept[t]], stats


__all__ = ["demonstrations", "scripted_policy", "perturb"]
