import pytest
import torch
from tensordict import TensorDict

from corde_rl.data.replay import make_replay_buffer

LENGTHS = [5, 1, 9, 3]


def toy_dataset():
    """observation = 100 * episode + step (all features), action = -(100 * episode + step)."""
    episode = torch.repeat_interleave(torch.arange(len(LENGTHS)), torch.tensor(LENGTHS))
    step = torch.cat([torch.arange(n) for n in LENGTHS])
    code = (100 * episode + step).float()
    return TensorDict({"observation": code[:, None].expand(-1, 4).clone(), "action": -code[:, None].expand(-1, 2).clone(),
                       "episode": episode, "step": step, "meta": {"phase": torch.zeros_like(step)}},
                      [len(step)])


@pytest.mark.parametrize("n_obs,horizon", [(1, 1), (2, 4), (3, 8)])
def test_windows_stay_in_episode_and_pad_with_edges(n_obs, horizon):
    buffer = make_replay_buffer(toy_dataset(), n_obs_steps=n_obs, horizon=horizon, batch_size=512)
    batch = buffer.sample()
    assert "meta" not in batch.keys()
    ep, t = batch["episode"], batch["step"]
    obs_code, act_code = batch["observation"][..., 0], -batch["action"][..., 0]
    length = torch.tensor(LENGTHS)[ep]
    # every entry belongs to the anchor's episode
    assert torch.equal((obs_code // 100).long(), ep[:, None].expand(-1, n_obs))
    assert torch.equal((act_code // 100).long(), ep[:, None].expand(-1, horizon))
    # history: steps t-n_obs+1..t clamped at 0 (first observation repeated)
    want_obs = (t[:, None] + torch.arange(-(n_obs - 1), 1)).clamp_min(0)
    assert torch.equal((obs_code % 100).long(), want_obs)
    # chunk: steps t..t+H-1 clamped at the last step (last action repeated), padding marked
    raw = t[:, None] + torch.arange(horizon)
    assert torch.equal((act_code % 100).long(), torch.minimum(raw, length[:, None] - 1))
    assert torch.equal(batch["action_is_pad"], raw > length[:, None] - 1)


def test_every_step_can_be_an_anchor():
    buffer = make_replay_buffer(toy_dataset(), n_obs_steps=2, horizon=4, batch_size=2000)
    batch = buffer.sample()
    assert len(set(zip(batch["episode"].tolist(), batch["step"].tolist()))) == sum(LENGTHS)


def test_tasks_are_sampled_in_balance_whatever_their_sizes():
    data = toy_dataset()
    task = torch.tensor([0] * 5 + [1] * 1 + [0] * 9 + [1] * 3)  # task 0: 14 steps, task 1: 4 steps
    data.set(("meta", "task"), task)
    buffer = make_replay_buffer(data, n_obs_steps=1, horizon=1, batch_size=20000,
                                generator=torch.Generator().manual_seed(0))
    episode = buffer.sample()["episode"]
    share_task1 = torch.isin(episode, torch.tensor([1, 3])).float().mean().item()
    assert abs(share_task1 - 0.5) < 0.02  # uniform anchors would give 4 / 18 = 0.22
    plain = make_replay_buffer(toy_dataset(), n_obs_steps=1, horizon=1, batch_size=20000)
    share_plain = torch.isin(plain.sample()["episode"], torch.tensor([1, 3])).float().mean().item()
    assert abs(share_plain - 4 / 18) < 0.02


def test_task_weights_set_each_tasks_share_and_leave_others_out():
    data = toy_dataset()
    data.set(("meta", "task"), torch.tensor([0] * 5 + [1] * 1 + [0] * 9 + [2] * 3))  # episode 3 is task 2
    buffer = make_replay_buffer(data, n_obs_steps=1, horizon=1, batch_size=20000, group_weights={0: 0.25, 2: 0.75},
                                generator=torch.Generator().manual_seed(0))
    episode = buffer.sample()["episode"]
    assert not torch.isin(episode, torch.tensor([1])).any()  # task 1 has no weight: never drawn
    assert abs((episode == 3).float().mean().item() - 0.75) < 0.02
    with pytest.raises(ValueError, match="lacks"):
        make_replay_buffer(data, n_obs_steps=1, horizon=1, batch_size=8, group_weights={5: 1.0})
    with pytest.raises(ValueError, match="no .*labels"):
        make_replay_buffer(toy_dataset(), n_obs_steps=1, horizon=1, batch_size=8, group_weights={0: 1.0})
