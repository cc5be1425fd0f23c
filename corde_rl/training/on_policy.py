"""On-policy replan rows (DAgger-style): the student's own warm replans as distillation inputs.

A plan per several control steps warm-starts from the rest of the previous plan. Rows cut from the
demonstrations (``distill.replan_fraction``) give the demonstrator's actions as that previous plan; a rolled-out
student meets its own plans, in states its own errors led to. ``OnPolicyReplans`` rolls the policy out at
its inference scheme at given training steps, keeps (observation history, the plan being replaced) at each
warm replan, and ``sample`` puts a share of them in every batch, marked ``replan_row``: the pipeline's
NoisingStep shifts, pads and noises them as the actor does, the teacher's chain from there is the target.
The rows kept are the hook's state, so a resumed distillation continues bit-identically.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict


def collect_replans(policy, task, *, n_episodes: int, seed: int, device="cpu", **sampling) -> TensorDict:
    """Rolls ``policy`` out on ``task`` at ``sampling``: at every warm replan, the observation history [n, O]
    and the previous plan [H, A] (raw, before the shift), with ``replan_row`` True; rows [N]."""
    from corde_rl.evaluation.rollouts import evaluate
    from corde_rl.evaluation.seeds import actor_and_env

    if sampling.get("warm_start") is None:
        raise ValueError("on-policy replan rows need warm-started replans (the scheme's warm_start is None)")
    actor, env = actor_and_env(policy, task, n_episodes=n_episodes, seed=seed, device=device, **sampling)
    seen: list[tuple[torch.Tensor, torch.Tensor]] = []
    actor.on_replan = lambda obs, plan: seen.append((obs.detach().cpu().clone(), plan.detach().cpu().clone()))
    evaluate(actor, env, max_steps=task.max_steps, seed=seed, device=device, skip_finished=True)
    env.close()
    if not seen:
        raise RuntimeError(f"no warm replan in {n_episodes} episodes of {task.name}: nothing to learn from")
    obs, plans = (torch.cat(parts) for parts in zip(*seen))
    return TensorDict({"observation": obs, "action": plans,
                       "replan_row": torch.ones(len(obs), dtype=torch.bool)}, batch_size=[len(obs)])


class OnPolicyReplans:
    """A training hook (``hook(batch, step)``) that collects at steps ``start``, ``start + every``, ... and a
    batch source whose ``sample()`` is ``buffer``'s batch with its last ``fraction`` rows replaced by
    collected ones (none before the first collection). Rows from every collection are kept (DAgger's
    aggregate), up to ``capacity`` (the oldest dropped). ``convert(rows, collection)`` turns the collected rows
    into the buffer's kind (e.g. plan inputs with the teacher's plans); ``row_keys`` are the keys a batch keeps."""

    def __init__(self, policy, task, *, buffer, fraction: float, start: int, every: int, episodes: int,
                 sampling: dict, device="cpu", seed: int = 0, capacity: int = 200_000, convert=None,
                 row_keys=("observation", "action", "replan_row")):
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"fraction must be in (0, 1], got {fraction}")
        if start < 0 or every < 1 or episodes < 1:
            raise ValueError(f"need start >= 0, every >= 1 and episodes >= 1, got {start}, {every}, {episodes}")
        self.policy, self.task, self.buffer, self.fraction = policy, task, buffer, float(fraction)
        self.start, self.every, self.episodes, self.capacity = int(start), int(every), int(episodes), int(capacity)
        self.sampling, self.device, self.seed = dict(sampling), device, int(seed)
        self.convert, self.row_keys = convert, tuple(row_keys)  # convert(collected rows, collection) -> rows
        self.rows: TensorDict | None = None
        self.collections = 0
        self.generator = torch.Generator().manual_seed(self.seed)

    def due(self, step: int) -> bool:
        return step + 1 >= self.start and (step + 1 - self.start) % self.every == 0

    def __call__(self, batch, step: int) -> None:
        if not self.due(step):
            return
        was_training = self.policy.training
        with torch.random.fork_rng(devices=[]):  # the training's random stream as without the rollouts
            new = collect_replans(self.policy, self.task, n_episodes=self.episodes, device=self.device,
                                  seed=self.seed + 1000 * (self.collections + 1), **self.sampling)
            if self.convert is not None:
                new = self.convert(new, self.collections)
        self.policy.train(was_training)
        self.collections += 1
        self.rows = new if self.rows is None else torch.cat([self.rows, new])[-self.capacity:]

    def sample(self) -> TensorDict:
        batch = self.buffer.sample()
        n = len(batch)
        keep = {k: torch.zeros(n, dtype=torch.bool, device=batch.device) if k == "replan_row" else batch.get(k)
                for k in self.row_keys}
        if self.rows is None:
            return TensorDict(keep, batch_size=[n], device=batch.device)
        m = max(1, int(round(self.fraction * n)))
        pick = torch.randint(len(self.rows), (m,), generator=self.generator)
        own = self.rows[pick].to(batch.device)
        out = {k: torch.cat([v[: n - m], own.get(k).to(v.dtype)]) for k, v in keep.items()}
        return TensorDict(out, batch_size=[n], device=batch.device)

    def state_dict(self) -> dict:
        return {"rows": None if self.rows is None else self.rows.to_dict(), "collections": self.collections,
                "generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        rows = state["rows"]
        self.rows = None if rows is None else TensorDict(rows, batch_size=[len(next(iter(rows.values())))])
        self.collections = int(state["collections"])
        self.generator.set_state(state["generator"])
