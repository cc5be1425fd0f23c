import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from corde_envs.avoiding import ACTION_LIMIT, AvoidingTask, START_XY
from corde_rl.envs import policy_env
from corde_rl.tasks import get_task
from corde_rl.tasks.avoiding import AvoidingEnv


def test_specs_plain_and_transformed():
    check_env_specs(AvoidingEnv(num_envs=3))
    check_env_specs(policy_env(AvoidingEnv(num_envs=3), n_obs_steps=2))


def test_reset_starts_at_d3il_start_and_history_is_padded():
    env = policy_env(AvoidingEnv(num_envs=2), n_obs_steps=3)
    td = env.reset()
    assert td["observation"].shape == (2, 3, 4)
    np.testing.assert_allclose(td["observation"][0, 0].numpy(), np.r_[START_XY, START_XY], atol=1e-6)
    assert torch.equal(td["observation"][:, 0], td["observation"][:, 2])


def test_position_controller_tracks_desired_xy():
    task = AvoidingTask(1)
    task.reset()
    for _ in range(5):
        res = task.step(np.array([[-0.01, 0.01]]))
    desired = START_XY + 5 * np.array([-0.01, 0.01])
    np.testing.assert_allclose(res.observation[0, :2], START_XY + 4 * np.array([-0.01, 0.01]), atol=1e-9)
    assert np.linalg.norm(task.ee_xy()[0] - desired) < 0.03  # lags about one step while moving
    for _ in range(10):
        task.step(np.zeros((1, 2)))
    assert np.linalg.norm(task.ee_xy()[0] - desired) < 1e-3  # and settles on the target


def test_straight_up_collides_with_layer_one_and_terminates():
    env = AvoidingEnv(num_envs=1)
    td = env.reset()
    for _ in range(40):
        td = env.step(td.set("action", torch.tensor([[0.0, 0.015]])))["next"]
        if td["done"].item():
            break
    assert td["collision"].item() and td["terminated"].item() and not td["success"].item()


def test_partial_reset_only_resets_masked_envs():
    env = AvoidingEnv(num_envs=2)
    td = env.reset()
    for _ in range(3):
        td = env.step(td.set("action", torch.full((2, 2), 0.01)))["next"]
    moved = td["observation"].clone()
    td = env.reset(td.set("_reset", torch.tensor([[True], [False]])))
    np.testing.assert_allclose(td["observation"][0, 2:].numpy(), START_XY, atol=1e-6)
    assert torch.allclose(td["observation"][1], moved[1])


def test_out_of_range_action_is_clipped_and_counted():
    env = AvoidingEnv(num_envs=2)
    td = env.reset()
    td = env.step(td.set("action", torch.tensor([[0.5, 0.0], [0.0, 0.001]])))["next"]
    assert td["action_clipped"].squeeze(-1).tolist() == [True, False]
    assert env.clipped_count == 1
    # the desired x moved by exactly the limit
    assert abs(env.task.desired[0, 0] - (START_XY[0] + ACTION_LIMIT)) < 1e-12


def test_seeded_start_noise_is_reproducible():
    a, b = AvoidingTask(3, start_noise=0.01, seed=5), AvoidingTask(3, start_noise=0.01, seed=5)
    np.testing.assert_array_equal(a.reset(), b.reset())
    assert not np.allclose(a.reset(), AvoidingTask(3, start_noise=0.01, seed=6).reset())


def test_non_finite_action_is_rejected():
    task = AvoidingTask(2)
    task.reset()
    try:
        task.step(np.array([[0.0, np.nan], [0.0, 0.0]]))
    except ValueError as err:
        assert "rows [0]" in str(err)
    else:
        raise AssertionError("NaN action accepted")


def test_normalization_transform_matches_the_policy_normalisers():
    from torchrl.envs import TransformedEnv

    from corde_rl.data.normalizer import Normalizer
    from corde_rl.envs import normalization

    obs_norm = Normalizer.fit(torch.tensor([[0.2, -0.3, 0.2, -0.3], [0.8, 0.4, 0.8, 0.4]]))
    act_norm = Normalizer.fit(torch.tensor([[-0.02, -0.01], [0.02, 0.015]]))
    env = TransformedEnv(AvoidingEnv(num_envs=1), normalization(obs_norm, act_norm))
    td = env.reset()
    raw = torch.tensor([[*START_XY, *START_XY]], dtype=torch.float32)
    assert torch.allclose(td["observation"], obs_norm.normalize(raw), atol=1e-6)
    # a normalised action of +1 in y is the top of the fitted action range: +0.015 m
    env.step(td.set("action", torch.tensor([[0.0, 1.0]])))
    assert abs(env.base_env.task.desired[0, 1] - (START_XY[1] + 0.015)) < 1e-6
    assert abs(env.base_env.task.desired[0, 0] - START_XY[0]) < 1e-6


def test_every_env_setting_reaches_the_env():
    task = get_task("avoiding", max_steps=7, action_limit=0.005, start_noise=0.01)
    env = task.make_env(4, seed=3)
    assert float(env.action_spec.space.high.max()) == pytest.approx(0.005) and task.max_steps == 7
    td = env.reset()
    assert not np.allclose(td["observation"][:, 2:4].numpy(), START_XY)  # start noise moved the starts
    steps = 0
    while not td.get("done", torch.zeros(1, dtype=torch.bool)).any():
        td = env.step(td.set("action", torch.full((4, 2), 0.01)))["next"]
        steps += 1
    assert steps == 7 and td["truncated"].all() and td["action_clipped"].all()


def test_unknown_env_setting_is_refused_by_name():
    import pytest

    with pytest.raises(ValueError, match="env.max_step is not a setting of task 'avoiding'"):
        get_task("avoiding", max_step=7)
