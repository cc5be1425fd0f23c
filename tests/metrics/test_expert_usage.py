import numpy as np
import torch

from corde_rl.metrics.expert_usage import active_experts, stage_alignment


def test_the_expert_chosen_at_a_replan_drives_every_step_until_the_next_one():
    # the route picks expert = the history's first coordinate; plans are drawn at steps 0, 3, 4
    route = lambda obs: (obs[:, -1, :1].long(), torch.ones(len(obs), 1))  # noqa: E731
    obs = np.zeros((6, 2, 1))
    obs[:, -1, 0] = [2, 5, 5, 1, 3, 0]
    replans = np.array([True, False, False, True, True, False])
    assert active_experts(route, obs, replans).tolist() == [2, 2, 2, 1, 3, 3]


def test_stage_alignment_is_one_when_experts_follow_the_phases():
    phases = [np.array([0, 0, 1, 1])]
    assert stage_alignment([np.array([4, 4, 1, 1])], phases) == 1.0
    assert stage_alignment([np.array([4, 1, 4, 1])], phases) < 0.1
