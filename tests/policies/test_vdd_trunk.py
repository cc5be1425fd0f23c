"""VDD on the teacher's trunk: its components are the teacher's one-call plans at the start, only the
LoRA experts, stds and gate train, and the trunk is left as it was."""
import numpy as np
import torch

from corde_rl.data.dataset import demos_to_tensordict
from corde_rl.data.replay import make_replay_buffer
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.nets.router import RouterNet
from corde_rl.policies.vdd import VDDPolicy
from corde_rl.training.vdd import train_vdd
from tests.policies.test_checkpoint import small_policy


def trunk_vdd(teacher, **kw):
    return VDDPolicy.from_teacher(teacher, "argmax", "trunk", **(dict(rank=2, gate_hidden=16, n_experts=3) | kw))


def test_each_component_starts_as_the_teachers_one_call_plan_from_its_own_noise():
    torch.manual_seed(0)
    teacher = small_policy()
    net = trunk_vdd(teacher, start=0.5).net
    obs = torch.randn(5, 2, 4)
    t = teacher.start_step(0.5)
    assert net.start_step == t == 7
    mean, std, log_gate = net(obs)
    ab = teacher.schedule.alpha_bar(torch.tensor(t))
    for z in range(3):
        x_t = net.start_chunk[z].expand(5, -1, -1)
        eps = teacher.denoiser(x_t, obs, torch.full((5,), t))
        torch.testing.assert_close(mean[:, z], (x_t - (1 - ab).sqrt() * eps) / ab.sqrt())
    assert (mean[:, 0] - mean[:, 1]).abs().max() > 1e-3  # different noises, different components
    with torch.no_grad():  # expert 1 moves off the teacher: only component 1 follows, through expert 1
        for layer in net.experts.lora_layers:
            layer.lora_b[1].normal_(0, 0.3)
        moved = net(obs)[0]
        x_t = net.start_chunk[1].expand(5, -1, -1)
        eps = net.experts.forward_routed(x_t, obs, torch.full((5,), t), torch.ones(5, 1, dtype=torch.long))[:, 0]
    torch.testing.assert_close(moved[:, [0, 2]], mean[:, [0, 2]])
    torch.testing.assert_close(moved[:, 1], (x_t - (1 - ab).sqrt() * eps) / ab.sqrt())
    assert (moved[:, 1] - mean[:, 1]).abs().max() > 1e-3
    index = torch.tensor([2, 1, 0, 1, 2])  # inference runs only the chosen expert: the same means
    torch.testing.assert_close(net.component_mean(obs, index), moved[torch.arange(5), index])
    torch.testing.assert_close(std, torch.full_like(std, 0.3))
    torch.testing.assert_close(log_gate.exp().sum(-1), torch.ones(5))
    # the start chunk is the zero chunk noised to the start level: unit noise scaled by sqrt(1 - ab)
    wide = trunk_vdd(teacher, n_experts=64, start=0.5).net.start_chunk
    assert abs(float(wide.std() / (1 - ab).sqrt()) - 1) < 0.05 and abs(float(wide.mean())) < 0.05


def test_only_lora_stds_and_gate_train_and_the_trunk_is_untouched():
    torch.manual_seed(0)
    teacher = small_policy()
    policy = trunk_vdd(teacher)
    lora = LoRAExperts(teacher.denoiser, n_experts=3, rank=2)
    gate = RouterNet(obs_dim=4, n_obs_steps=2, n_experts=3, hidden=16)
    n_lora = sum(p.numel() for p in lora.lora_parameters())
    assert policy.params_trainable == n_lora + 3 * 8 * 2 + sum(p.numel() for p in gate.parameters())
    trunk_before = {k: v.clone() for k, v in policy.net.experts.trunk.state_dict().items() if "lora" not in k}
    lora_before = [p.clone() for p in policy.net.expert_parameters()]
    episodes = [dict(observation=np.random.randn(20, 4) * 0.1, action=np.random.randn(20, 2) * 0.01) for _ in range(4)]
    buffer = make_replay_buffer(demos_to_tensordict(episodes), horizon=8, n_obs_steps=2, batch_size=8)
    train_vdd(policy, teacher, buffer=buffer, steps=5, expert_steps=1, t_range=(1, 4), progress=False)
    after = policy.net.experts.trunk.state_dict()
    assert all(torch.equal(after[k], v) for k, v in trunk_before.items())
    assert all(not torch.equal(a, p) for a, p in zip(lora_before, policy.net.expert_parameters()))
    assert all(p.grad is None for p in teacher.parameters())
