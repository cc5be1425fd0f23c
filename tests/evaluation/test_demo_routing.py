"""The demonstrations' stage alignment: windows as the replay buffer builds them, NMI that sees the stages."""
import numpy as np
import torch

from corde_rl.data.dataset import demos_to_tensordict
from corde_rl.data.replay import make_replay_buffer
from corde_rl.evaluation.demo_routing import demo_stage_routing, demo_windows


def _demos(n_episodes=6, length=12, n_tasks=2, seed=0):
    """Episodes whose observation's first entry is the stage (0-2 by thirds) and whose second counts steps."""
    rng = np.random.default_rng(seed)
    demos = []
    for e in range(n_episodes):
        phase = np.arange(length) * 3 // length
        obs = np.stack([phase, np.arange(length) + 100 * e, rng.normal(size=length)], 1)
        demos.append({"observation": obs, "action": rng.normal(size=(length, 2)), "phase": phase, "task": e % n_tasks})
    return demos_to_tensordict(demos)


def test_windows_are_the_replay_buffers_observation_windows():
    td = _demos()
    n = 3
    windows = demo_windows(td["observation"], td["episode"], n)
    buffer = make_replay_buffer(td, n_obs_steps=n, horizon=4, batch_size=64)
    sample = buffer.sample()
    for obs in sample["observation"]:  # each sampled window is the demo window ending at its last step
        step = int(torch.nonzero(td["observation"][:, 1] == obs[-1, 1]).item())
        torch.testing.assert_close(windows[step], obs)
    assert (windows[0] == td["observation"][0]).all()  # before the start: the first observation repeated


def test_a_router_that_reads_the_stage_aligns_one_that_ignores_it_does_not():
    td = _demos()
    by_stage = lambda obs: (obs[:, -1, :1].long(), torch.ones(len(obs), 1))  # noqa: E731
    report = demo_stage_routing(by_stage, td, n_obs_steps=2, n_experts=4)
    assert report["stage_nmi"] == 1.0 and report["steps"] == len(td)
    assert np.allclose(report["experts_by_stage"][1], [0, 1, 0, 0])
    assert abs(sum(report["stage_share"].values()) - 1) < 1e-9
    # the (task, stage) pair has 6 labels for 3 experts: less than all of it explained
    assert 0.5 < report["task_stage_nmi"] < 1.0
    constant = lambda obs: (torch.zeros(len(obs), 1, dtype=torch.long), torch.ones(len(obs), 1))  # noqa: E731
    assert demo_stage_routing(constant, td, n_obs_steps=2, n_experts=4)["stage_nmi"] == 0.0
    by_episode = lambda obs: ((obs[:, -1, 1] // 100).long()[:, None] % 4, torch.ones(len(obs), 1))  # noqa: E731
    assert demo_stage_routing(by_episode, td, n_obs_steps=2, n_experts=4)["stage_nmi"] < 0.05


def test_without_stage_labels_there_is_nothing_to_report(tmp_path):
    td = _demos().exclude("meta")
    route = lambda obs: (torch.zeros(len(obs), 1, dtype=torch.long), torch.ones(len(obs), 1))  # noqa: E731
    assert demo_stage_routing(route, td, n_obs_steps=2, n_experts=2, run_dir=tmp_path) is None
    with_labels = demo_stage_routing(route, _demos(), n_obs_steps=2, n_experts=2, run_dir=tmp_path)
    assert with_labels is not None and (tmp_path / "experts_by_demo_stage.png").exists()
