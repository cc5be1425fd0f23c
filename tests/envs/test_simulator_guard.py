"""NaN guards on the way into and out of the simulator (SimulatorGuard in policy_env)."""
import pytest
import torch

from corde_rl.envs.transforms import NonFiniteAction
from corde_rl.evaluation.seeds import evaluate_policy
from corde_rl.tasks import get_task
from tests.conftest import tiny_policy


def test_a_nan_state_truncates_that_episode_flags_and_counts_it(monkeypatch):
    task = get_task("avoiding", max_steps=20)
    make_env = task.make_env

    def unstable(*args, **kwargs):
        env = make_env(*args, **kwargs)
        step, calls = env._step, {"n": 0}

        def _step(td):
            out = step(td)
            calls["n"] += 1
            if calls["n"] == 5:  # env row 1 blows up at its 5th step
                out["observation"][1] = float("nan")
            return out

        env._step = _step
        return env

    monkeypatch.setattr(task, "make_env", unstable)
    result = evaluate_policy(tiny_policy(task), task, n_episodes=4, seed=0, nfe=1, sampler="ddim")
    assert result.failures["sim_unstable"].tolist() == [False, True, False, False]
    assert result.lengths[1] == 5 and not result.success[1]
    assert result.metrics(task.n_modes)["sim_unstable_rate"] == 0.25
    assert all(bool(torch.isfinite(torch.as_tensor(o)).all()) for o in result.observations)


def test_a_nan_action_stops_naming_the_rows_and_the_step():
    task = get_task("avoiding", max_steps=10)
    policy = tiny_policy(task)
    with torch.no_grad():
        policy.action_normalizer.high.fill_(float("nan"))
    with pytest.raises(NonFiniteAction, match=r"NaN/inf in env rows \[0, 1\] at episode steps \[0, 0\]"):
        evaluate_policy(policy, task, n_episodes=2, seed=0, nfe=1, sampler="ddim")
