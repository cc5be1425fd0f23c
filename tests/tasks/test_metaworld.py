"""Meta-World through the task layer: specs, truncation, success, the task id, splits, demonstrations."""
import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from corde_rl.tasks.metaworld import MT10_NAMES
from corde_rl.tasks.metaworld.demonstrator import perturb, scripted_policy
from corde_rl.tasks.metaworld.env import MW_OBS_DIM, MetaWorldEnv
from corde_rl.tasks.registry import get_task

pytest.importorskip("metaworld")


def step_scripted(env, td, steps):
    """Steps every row with its task's scripted policy; returns the 'next' tensordicts."""
    policies = [scripted_policy(env.env_names[t]) for t in env.task_id]
    out = []
    for _ in range(steps):
        action = np.stack([p.get_action(o) for p, o in zip(policies, env._obs)])
        td = env.step(td.set("action", torch.as_tensor(action, dtype=torch.float32)))["next"]
        out.append(td)
    return out


def test_specs_task_ids_and_registry():
    task = get_task("mt10")
    assert task.obs_dim == MW_OBS_DIM + 10 and task.action_dim == 4 and task.groups == list(MT10_NAMES)
    env = task.make_env(12, seed=0)
    check_env_specs(env)
    td = env.reset()
    assert td["observation"].shape == (12, 49)
    assert td["task_id"].tolist() == [i % 10 for i in range(12)]  # the tasks in turn
    assert torch.equal(td["observation"][:, MW_OBS_DIM:].argmax(-1), td["task_id"])  # the one-hot tail
    one = get_task("mt1", env_names=["push-v3"])
    assert one.obs_dim == MW_OBS_DIM and one.make_env(2).reset()["observation"].shape == (2, MW_OBS_DIM)
    with pytest.raises(ValueError, match="'pushh-v3' is not a Meta-World v3 env"):
        get_task("mt1", env_names=["pushh-v3"]).make_env(1)
    with pytest.raises(ValueError, match="distinct"):
        get_task("mt1", env_names=["push-v3", "push-v3"])


def test_the_horizon_truncates_and_success_terminates():
    env = MetaWorldEnv(env_names=["reach-v3"], num_envs=2, max_steps=4, seed=0)
    td = env.reset()
    for t in range(4):  # standing still: no success
        td = env.step(td.set("action", torch.zeros(2, 4)))["next"]
        assert not td["terminated"].any() and bool(td["truncated"].all()) == (t == 3)
    assert td["done"].all()
    env = MetaWorldEnv(env_names=["reach-v3"], num_envs=2, max_steps=200, seed=0)
    outs = step_scripted(env, env.reset(), 120)
    first = [next(t for t, o in enumerate(outs) if o["success"][i]) for i in range(2)]
    for i, t in enumerate(first):  # Meta-World's own success check ends the episode, as termination
        assert outs[t]["terminated"][i] and outs[t]["done"][i] and not outs[t]["truncated"][i]


def test_partial_reset_and_held_out_variations():
    env = MetaWorldEnv(env_names=["push-v3"], num_envs=3, seed=5)
    td = env.reset()
    before = td["observation"].clone()
    td = env.step(td.set("action", torch.ones(3, 4) * 0.5))["next"]
    td.set("_reset", torch.tensor([[False], [True], [False]]))
    after = env.reset(td)["observation"]
    assert not torch.equal(after[1], before[1])  # row 1: a new variation, the hand back home
    assert torch.allclose(after[1, :3], before[1, :3], atol=1e-2)
    assert not torch.allclose(after[0], before[0])  # row 0 moved on, untouched by the reset
    demo = MetaWorldEnv(env_names=["push-v3"], num_envs=3, split="demos", seed=5).reset()["observation"]
    again = MetaWorldEnv(env_names=["push-v3"], num_envs=3, seed=5).reset()["observation"]
    assert torch.equal(again, before)  # a seed repeats its variations
    assert not torch.isclose(demo[:, -3:], before[:, -3:]).all(-1).any()  # the demo split never shares a goal


def test_demonstrations_are_balanced_successes():
    task = get_task("mt10", max_steps=300)
    demos = task.demonstrations(12, seed=0)
    counts = np.bincount([d["task"] for d in demos], minlength=10)
    assert counts.tolist() == [2, 2] + [1] * 8  # 12 over 10 tasks, the first ones one more
    stats = task.last_demo_stats
    assert set(stats["demo_success_before_filter"]) == set(MT10_NAMES)
    for d in demos:
        env_id = d["observation"][0, MW_OBS_DIM:].argmax()
        assert env_id == d["task"] and d["observation"].shape[1] == 49 and len(d["action"]) == len(d["observation"])
        assert np.abs(d["action"]).max() <= 1.0


def test_perturbation_scales_noises_and_pauses():
    rng = np.random.default_rng(0)
    action = np.tile([0.5, -0.5, 0.2, 1.0], (4000, 1))
    out = perturb(action, rng=rng, speed=np.full(4000, 0.5), noise=0.1, pausing=np.arange(4000) < 1000)
    assert np.allclose(out[:1000, :3], 0.0) and np.allclose(out[1000:, :3].mean(0), [0.25, -0.25, 0.1], atol=0.01)
    assert abs(out[1000:, 0].std() - 0.1) < 0.01
    assert np.abs(out).max() <= 1.0 and out[:1000, 3].mean() > 0.9  # clipped; the grip kept while pausing


def test_the_task_id_reaches_a_trained_policy():
    """A toy teacher on two tasks whose observations differ only in the one-hot: opposite actions."""
    from tensordict import TensorDict

    from corde_rl.data.replay import make_replay_buffer
    from corde_rl.policies.diffusion import DiffusionPolicy
    from corde_rl.training.teacher import train_diffusion_policy

    torch.manual_seed(0)
    n, length = 32, 6
    task = torch.arange(n) % 2
    obs = torch.zeros(n, length, 3)
    obs[torch.arange(n), :, 1 + task] = 1.0  # feature 0 the same for both, then the one-hot
    action = torch.where(task == 0, 0.8, -0.8)[:, None, None].expand(n, length, 1)
    data = TensorDict({"observation": obs.reshape(-1, 3), "action": action.reshape(-1, 1).clone(),
                       "episode": torch.arange(n).repeat_interleave(length),
                       "step": torch.arange(length).repeat(n), "meta": {"task": task.repeat_interleave(length)}},
                      [n * length])
    policy = DiffusionPolicy(obs_dim=3, action_dim=1, horizon=2, n_obs_steps=1, n_action_steps=1,
                             denoiser={"kind": "mlp", "hidden": 64, "n_layers": 2}, num_diffusion_steps=16)
    policy.set_normalizers(data["observation"], data["action"])
    buffer = make_replay_buffer(data, n_obs_steps=1, horizon=2, batch_size=64)
    policy = train_diffusion_policy(policy, buffer, steps=300, warmup=10, ema_decay=0.9, progress=False)
    probe = torch.tensor([[[0.0, 1.0, 0.0]], [[0.0, 0.0, 1.0]]]).repeat(8, 1, 1)
    plan = policy.sample_chunk(probe, nfe=8, sampler="ddim", generator=torch.Generator().manual_seed(0))
    first, second = plan[0::2, 0, 0], plan[1::2, 0, 0]
    assert (first > 0.4).all() and (second < -0.4).all()


def test_a_horizon_too_short_for_the_scripted_policy_fails_clearly():
    with pytest.raises(RuntimeError, match="never succeeded on \\['push-v3'\\].*env.max_steps=5"):
        get_task("mt1", env_names=["push-v3"], max_steps=5).demonstrations(2, seed=0)
