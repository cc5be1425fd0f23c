"""Evaluation in worker processes (MultiSyncCollector) gives the episodes of the one-process block path."""
import numpy as np
import pytest

from corde_rl.evaluation.seeds import evaluate_over_seeds, evaluate_policy
from corde_rl.tasks import get_task
from tests.conftest import tiny_policy


@pytest.fixture(scope="module")
def policy():
    return tiny_policy(get_task("avoiding", max_steps=30))


def test_two_workers_give_the_episodes_of_two_blocks_run_in_turn(policy):
    task = get_task("avoiding", max_steps=30)
    task.max_envs = 4  # the one-process path then runs the same two blocks of 4, one after the other
    sampling = {"nfe": 2, "sampler": "ddim"}
    serial = evaluate_policy(policy, task, n_episodes=8, seed=3, **sampling)
    parallel = evaluate_policy(policy, task, n_episodes=8, seed=3, workers=2, **sampling)
    assert np.array_equal(serial.lengths, parallel.lengths)
    assert np.array_equal(serial.success, parallel.success)
    for a, b in zip(serial.observations, parallel.observations):
        np.testing.assert_allclose(a, b, atol=1e-5)
    assert serial.metrics(task.n_modes) .keys() == parallel.metrics(task.n_modes).keys()


def test_workers_must_split_the_episodes_evenly(policy):
    task = get_task("avoiding", max_steps=10)
    with pytest.raises(ValueError, match="eval.workers=3 must divide eval.n_episodes=8"):
        evaluate_over_seeds(policy, task, seeds=[0], n_episodes=8, workers=3, progress=False, nfe=1)


def test_the_ray_backend_gives_the_same_episodes(policy):
    pytest.importorskip("ray", reason="the Ray backend needs `pip install ray` (not part of corde-rl[all])")
    task = get_task("avoiding", max_steps=20)
    task.max_envs = 4
    serial = evaluate_policy(policy, task, n_episodes=8, seed=5, nfe=1, sampler="ddim")
    remote = evaluate_policy(policy, task, n_episodes=8, seed=5, workers=2, backend="ray", nfe=1, sampler="ddim")
    assert np.array_equal(serial.lengths, remote.lengths) and np.array_equal(serial.success, remote.success)


def test_throughput_counts_every_collected_step_and_the_policy_time_of_every_process(policy):
    """env-steps/s and the policy's share: the steps the collector ran (every row, at least each first episode),
    and the policy's wall time as the per-row entries in the batch add it up, which in one process is the
    clock's own total, and in two worker processes at most the two processes' time."""
    from corde_rl.evaluation.clock import PolicyClock
    from corde_rl.evaluation.rollouts import evaluate
    from corde_rl.evaluation.seeds import actor_and_env

    task = get_task("avoiding", max_steps=30)
    actor, env = actor_and_env(policy, task, n_episodes=4, seed=1, nfe=2, sampler="ddim")
    clock = PolicyClock(actor)
    result = evaluate(clock, env, max_steps=task.max_steps, seed=1, on_start=clock.reset)
    env.close()
    assert result.env_steps >= result.lengths.sum() and result.env_steps % 4 == 0
    assert clock.calls == result.env_steps // 4 and np.isclose(result.policy_seconds, clock.seconds, rtol=1e-6)
    one = result.metrics()
    assert one["env_steps_per_s"] == pytest.approx(result.env_steps / result.seconds)
    assert 0 < one["policy_share"] <= 1 and one["eval_processes"] == 1
    parallel = evaluate_policy(policy, task, n_episodes=8, seed=3, workers=2, nfe=2, sampler="ddim")
    two = parallel.metrics()
    assert two["eval_processes"] == 2 and parallel.env_steps >= parallel.lengths.sum()
    assert 0 < two["policy_share"] <= 1 and parallel.policy_seconds > 0
