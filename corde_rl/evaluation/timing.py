"""Where a rollout's time goes, per control step: the policy's own compute, the simulator, the rest.

``timed_evaluate`` runs ``evaluate`` with the actor and the base env's ``_step`` timed; the
collector's own share (transforms, primers, tensordict plumbing) is the loop's time minus both.
One control step is one step of the batched env (all N envs act once).
"""
import time

from corde_rl.evaluation.clock import PolicyClock
from corde_rl.evaluation.rollouts import RolloutResult, evaluate


TimedActor = PolicyClock  # the actor with its calls' wall time added up (``seconds``, ``calls``)


class _TimedStep:
    """Replaces ``env._step`` on one env instance, adding up its wall time."""

    def __init__(self, env):
        self.env, self.original, self.seconds = env, env._step, 0.0

    def reset(self) -> None:
        self.seconds = 0.0

    def __call__(self, td):
        start = time.perf_counter()
        out = self.original(td)
        self.seconds += time.perf_counter() - start
        return out

    def __enter__(self):
        self.env._step = self
        return self

    def __exit__(self, *exc):
        del self.env._step  # back to the class's method


def timed_evaluate(actor, env, *, max_steps: int, seed: int | None = None, failure_keys=(),
                   device=None) -> tuple[RolloutResult, dict]:
    """``evaluate`` plus ms per control step: ``policy`` (the actor), ``simulator`` (the base env's
    ``_step``), ``collector`` (the rest of the loop) and ``loop`` (all of it)."""
    timed = TimedActor(actor, device)
    base = getattr(env, "base_env", env)
    with _TimedStep(base) as sim:
        result = evaluate(timed, env, max_steps=max_steps, seed=seed, failure_keys=failure_keys, device=device,
                          on_start=lambda: (timed.reset(), sim.reset()))
    steps = max(timed.calls, 1)
    loop = result.seconds / steps * 1000
    policy, simulator = timed.seconds / steps * 1000, sim.seconds / steps * 1000
    return result, {"policy_ms_per_step": policy, "simulator_ms_per_step": simulator,
                    "collector_ms_per_step": loop - policy - simulator, "loop_ms_per_step": loop,
                    "control_steps": timed.calls, "num_envs": int(env.batch_size[0])}
