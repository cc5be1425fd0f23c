"""``make_actor``: any corde_rl policy (teacher, CoRDE, VDD) as a TorchRL actor for any collector."""
from corde_rl.policies.chunked import ChunkedActor


def make_actor(policy, n_action_steps: int | None = None, *, warm_start: float | None = None, nfe: int | None = None,
               fresh_nfe: int | None = None, sampler: str = "ancestral", fresh_start: float | None = None, refine_start: float | None = None,
               noise_persistence: float | None = None, seed: int | None = None) -> ChunkedActor:
    """A ``ChunkedActor`` over ``policy.make_planner(...)``: a plan per ``n_action_steps`` steps (default:
    the policy's own), warm-started replans with ``warm_start``, AR(1)-correlated plan noise with ``noise_persistence``. Append ``actor.primer()`` and an
    ``InitTracker`` to the env (``corde_rl.envs.policy_env`` does both), or let ``evaluate`` do it."""
    planner = policy.make_planner(nfe=nfe, sampler=sampler, fresh_start=fresh_start, refine_start=refine_start,
                                  fresh_nfe=fresh_nfe)
    actor = ChunkedActor(planner, n_action_steps=int(n_action_steps or policy.n_action_steps),
                         horizon=policy.horizon, action_dim=policy.action_dim, warm_start=warm_start,
                         noise_persistence=noise_persistence)
    actor.manual_seed(seed)
    return actor
