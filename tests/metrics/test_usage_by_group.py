import numpy as np

from corde_rl.metrics.expert_usage import plot_usage_by_group, usage_by_group


def test_usage_by_group_counts_steps_per_task(tmp_path):
    experts = [np.array([0, 0, 1]), np.array([2]), np.array([1, 1]), np.array([0])]
    groups = np.array([0, 1, 0, 2])
    usage = usage_by_group(experts, groups, n_groups=4, n_experts=3)
    assert np.allclose(usage[0], [2 / 5, 3 / 5, 0]) and np.allclose(usage[1], [0, 0, 1])
    assert np.allclose(usage[2], [1, 0, 0]) and np.allclose(usage[3], 0)  # a task without episodes: zeros
    assert plot_usage_by_group(usage, ["a", "b", "c", "d"], tmp_path / "u.png").exists()
