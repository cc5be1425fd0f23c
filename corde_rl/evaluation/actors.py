"""An evaluation actor for a policy at given sampling settings, checked; the calls a fresh plan takes."""
from corde_rl.policies.actor import make_actor

SAMPLING_KEYS = ("nfe", "fresh_nfe", "sampler", "fresh_start", "warm_start", "refine_start", "n_action_steps", "noise_persistence")


def fresh_plan_nfe(policy, nfe: int | None, *, fresh_start: float | None = None, refine_start: float | None = None,
                   fresh_nfe: int | None = None) -> int:
    """The network calls a fresh plan really takes (``fresh_nfe`` or ``nfe`` steps of the chain below its start,
    + 1 to refine), 1 for VDD."""
    nfe = nfe if fresh_nfe is None else fresh_nfe
    schedule = getattr(getattr(policy, "teacher", policy), "schedule", None)
    if schedule is None:
        return 1
    steps = schedule.num_steps
    if fresh_start is not None:
        steps = getattr(policy, "teacher", policy).start_step(fresh_start, "fresh_start") + 1
    return (steps if nfe is None else min(int(nfe), steps)) + (refine_start is not None)


def make_eval_actor(policy, *, seed: int | None = None, **sampling):
    """``make_actor(policy, ...)`` at ``sampling`` (``SAMPLING_KEYS``, checked), seeded ``seed``."""
    unknown = sorted(set(sampling) - set(SAMPLING_KEYS))
    if unknown:
        raise TypeError(f"unknown sampling settings {unknown}; known: {list(SAMPLING_KEYS)}")
    fresh = sampling.get("fresh_start")
    for name in ("nfe", "fresh_nfe"):
        nfe = sampling.get(name)
        if nfe is not None and fresh is not None and fresh_plan_nfe(policy, nfe, fresh_start=fresh) < int(nfe):
            available = fresh_plan_nfe(policy, None, fresh_start=fresh)
            raise ValueError(f"eval.{name}={nfe}: a fresh plan from fresh_start={fresh} has only {available} steps "
                             f"below it; ask for at most {available} (or a later fresh_start)")
    rest = {k: v for k, v in sampling.items() if k != "n_action_steps" and v is not None}
    return make_actor(policy, sampling.get("n_action_steps"), seed=seed, **rest)
