from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from torchrl.envs.utils import check_env_specs

from corde_rl.tasks.reach import COMMIT_X, GOALS, ReachEnv, ReachTask
from corde_rl.tasks.registry import get_task

CONFIG = Path(__file__).resolve().parents[2] / "recipes" / "config" / "task" / "reach.yaml"


def run(env, action, steps, td=None):
    """Steps a constant action [2] in every row; returns the list of 'next' tensordicts."""
    td = env.reset() if td is None else td
    out = []
    for _ in range(steps):
        td = env.step(td.set("action", torch.as_tensor(action, dtype=torch.float32).expand(*env.batch_size, 2)))["next"]
        out.append(td)
    return out


def test_specs_and_registry():
    check_env_specs(ReachEnv(num_envs=3, seed=0))
    check_env_specs(ReachTask(start_noise=0.02).make_env(4, seed=1))
    task = get_task("reach", max_steps=7)
    assert isinstance(task, ReachTask) and task.max_steps == 7
    assert (task.obs_dim, task.action_dim, task.n_modes, task.n_phases) == (4, 2, 2, 2)
    td = task.make_env(5).reset()
    assert td["observation"].shape == (5, 4) and td["observation"].dtype == torch.float32
    assert td["mode"].shape == (5,) and td["mode"].dtype == torch.int64 and (td["mode"] == -1).all()
    with pytest.raises(ValueError, match="not a setting"):
        ReachTask(speed=3)


def test_config_matches_the_task_defaults():
    text = CONFIG.read_text()
    assert text.startswith("# @package _global_\n")
    cfg = yaml.safe_load(text)
    assert cfg["task"]["name"] == "reach" and cfg["data"]["n_demos"] == 96
    assert cfg["env"] == ReachTask.default_settings and cfg["task"]["demo"] == ReachTask.demo_defaults


def test_max_steps_truncates():
    steps = run(ReachTask(max_steps=5).make_env(2), [0.0, 0.0], 5)
    assert not any(td["done"].any() for td in steps[:4])
    assert steps[4]["truncated"].all() and steps[4]["done"].all() and not steps[4]["terminated"].any()


def test_action_limit_bounds_and_clips():
    env = ReachTask(action_limit=0.01).make_env(1)
    assert torch.allclose(env.action_spec.space.high, torch.full((1, 2), 0.01))
    assert torch.allclose(env.action_spec.space.low, torch.full((1, 2), -0.01))
    small = run(env, [0.005, 0.0], 3)
    assert not any(td["action_clipped"].any() for td in small) and env.clipped_count == 0
    big = run(env, [0.0, 0.03], 10)
    assert all(td["action_clipped"].all() for td in big) and env.clipped_count == 10
    settled = run(env, [0.0, 0.0], 20, td=big[-1])[-1]["observation"][0]
    assert torch.allclose(settled[:2], torch.tensor([0.0, 0.1]), atol=2e-3)  # 10 clipped steps of 0.01
    assert ReachEnv(num_envs=1).action_spec.space.high.max().item() == pytest.approx(0.05)


def test_goal_radius_sets_success_and_termination():
    right = GOALS[1] / np.linalg.norm(GOALS[1]) * 0.02  # straight at the right goal, 2 cm a step

    def first_success(radius):
        steps = run(ReachTask(goal_radius=radius).make_env(1), right, 40)
        t = next(i for i, td in enumerate(steps) if td["success"].item())
        td = steps[t]
        assert td["terminated"].item() and td["done"].item() and td["reward"].item() == 1.0 and td["mode"].item() == 1
        assert np.linalg.norm(td["observation"][0, :2].numpy() - GOALS[1]) <= radius
        return t

    assert first_success(0.15) < first_success(0.05) < 40
    tight = run(ReachTask(goal_radius=0.002, max_steps=40).make_env(1), right, 40)
    assert not any(td["success"].any() for td in tight) and tight[-1]["truncated"].item()


def test_start_noise_moves_the_start():
    assert (ReachTask().make_env(8, seed=0).reset()["observation"] == 0).all()
    env = ReachTask(start_noise=0.03).make_env(64, seed=0)
    xy = env.reset()["observation"][:, :2]
    assert xy.abs().max() <= 0.03 and xy.std(0).min() > 0.01
    assert (env.reset()["observation"][:, 2:] == 0).all()  # at rest
    env.set_seed(3)
    a = env.reset()["observation"]
    env.set_seed(3)
    assert torch.equal(a, env.reset()["observation"])


def test_mode_is_fixed_once_the_disc_commits_to_a_side():
    env = ReachEnv(num_envs=1)
    left = run(env, [-0.02, 0.02], 12)
    x = np.array([td["observation"][0, 0].item() for td in left])
    mode = np.array([td["mode"].item() for td in left])
    assert ((mode == -1) == (np.minimum.accumulate(x) > -COMMIT_X)).all() and mode[-1] == 0
    back = run(env, [0.05, 0.0], 15, td=left[-1])  # swing right: the mode stays left
    assert back[-1]["observation"][0, 0] > COMMIT_X and all(td["mode"].item() == 0 for td in back)


def test_partial_reset_resets_only_masked_rows():
    env = ReachTask(max_steps=6).make_env(4)
    before = run(env, [0.05, 0.02], 3)[-1]
    mask = torch.tensor([True, False, True, False])
    # TorchRL's partial reset: the rows not reset keep the input's entries
    after = env.reset(before.clone().set("_reset", mask[:, None]))
    assert (after["observation"][mask] == 0).all() and (after["mode"][mask] == -1).all()
    assert torch.equal(after["observation"][~mask], before["observation"][~mask])
    assert not after["done"].any()
    steps = run(env, [0.0, 0.0], 3, td=after)
    first, last = steps[0]["observation"], steps[-1]["observation"]
    assert (first[mask] == 0).all()  # the reset discs stay at rest at the start
    assert (first[~mask, :2] > before["observation"][~mask, :2]).all()  # the others move on
    assert (steps[-1]["mode"][~mask] == 1).all() and (steps[-1]["mode"][mask] == -1).all()
    assert last.shape == (4, 4) and steps[-1]["truncated"].squeeze(-1).tolist() == [False, True, False, True]


def test_demonstration_replays_through_the_env_with_its_mode():
    task = ReachTask()
    demos = task.demonstrations(6, seed=3)
    assert {d["mode"] for d in demos} == {0, 1}
    for demo in demos:
        T = len(demo["action"])
        assert demo["observation"].shape == (T, 4) and demo["action"].shape == (T, 2) and demo["phase"].shape == (T,)
        assert np.abs(demo["action"]).max() <= task.settings["action_limit"] + 1e-7
        env = task.make_env(1)
        td = env.reset()
        for t in range(T):
            np.testing.assert_allclose(td["observation"][0].numpy(), demo["observation"][t], atol=1e-5)
            assert not td["done"].any() if t else True
            td = env.step(td.set("action", torch.as_tensor(demo["action"][t:t + 1])))["next"]
        assert td["success"].item() and td["terminated"].item() and td["mode"].item() == demo["mode"]
        np.testing.assert_array_equal(demo["phase"], task.phase(demo["observation"]))
        assert demo["phase"][0] == 0 and demo["phase"][-1] == 1 and (np.diff(demo["phase"]) >= 0).all()


def test_demos_follow_left_prob_and_report_progress():
    class Bar:
        n = 0

        def update(self, k):
            self.n += k

    bar = Bar()
    demos = ReachTask().demonstrations(40, seed=1, progress=bar, left_prob=0.25)
    modes = np.array([d["mode"] for d in demos])
    assert len(demos) == bar.n == 40 and (modes == 0).sum() == 10
    assert {d["mode"] for d in ReachTask().demonstrations(10, seed=2, left_prob=1.0)} == {0}
    with pytest.raises(ValueError, match="not a demonstrator setting"):
        ReachTask().demonstrations(4, seed=0, colour=1)


def test_seeding_gives_identical_demos():
    a, b = (ReachTask().demonstrations(8, seed=11) for _ in range(2))
    c = ReachTask().demonstrations(8, seed=12)
    for x, y in zip(a, b):
        assert x["mode"] == y["mode"]
        for k in ("observation", "action", "phase"):
            np.testing.assert_array_equal(x[k], y[k])
    assert any(len(x["action"]) != len(z["action"]) or not np.array_equal(x["action"], z["action"])
               for x, z in zip(a, c))


def test_hooks_and_scene(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    task = ReachTask(goal_radius=0.08)
    obs = np.array([[0.1, 0.1, 0.0, 0.0], [0.2, 0.3, 1.0, 1.0]])
    np.testing.assert_array_equal(task.trajectory(obs), obs[:, :2])
    np.testing.assert_array_equal(task.progress(obs), [0.1, 0.3])
    np.testing.assert_array_equal(task.phase(np.array([[0, 0.2, 0, 0], [0, 0.21, 0, 0]])), [0, 1])
    assert "<mujoco" in task.fingerprint() and isinstance(task.progress_label, str)
    fig, ax = plt.subplots()
    task.draw_scene(ax)
    assert len(ax.patches) == 2 and ax.patches[0].get_radius() == pytest.approx(0.08)
    fig.savefig(tmp_path / "scene.png")
    plt.close(fig)


def test_rollout_resets_finished_rows_by_itself():
    env = ReachTask(max_steps=5).make_env(3, seed=0)
    roll = env.rollout(12, break_when_any_done=False)  # random actions; truncation at 5 and 10
    done = roll["next", "done"].squeeze(-1)
    assert done[:, [4, 9]].all()
    assert done.sum().item() == 6 and (roll["observation"][:, [5, 10]] == 0).all()
