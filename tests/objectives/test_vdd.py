"""VDD: responsibilities by hand, which parameters each loss trains, and the variational fit itself."""
import math

import pytest
import torch
from tensordict import TensorDict

from corde_rl.diffusion.schedule import NoiseSchedule
from corde_rl.objectives.vdd import VDDLoss, gaussian_log_prob, vdd_responsibilities
from corde_rl.policies.vdd import VDDPolicy
from corde_rl.utils.checkpoint import load_checkpoint, save_checkpoint
from corde_rl.training.vdd import vdd_pipeline
from tests.policies.test_checkpoint import small_policy


class GaussianTeacher:
    """The exact epsilon of clean data N(m, s^2) (per dimension) under ``schedule``."""

    prediction_type = "epsilon"

    def __init__(self, m: float, s: float, steps: int = 16):
        self.m, self.s, self.schedule = m, s, NoiseSchedule(steps)

    def denoiser(self, x_t, obs, t):
        ab = self.schedule.alpha_bar(t).reshape(-1, 1, 1)
        score = -(x_t - ab.sqrt() * self.m) / (ab * self.s ** 2 + 1 - ab)
        return -(1 - ab).sqrt() * score


def test_gaussian_log_prob_matches_torch_distributions():
    x, mean, std = torch.randn(3, 5), torch.randn(3, 5), torch.rand(3, 5) + 0.1
    expected = torch.distributions.Normal(mean, std).log_prob(x).sum(-1)
    torch.testing.assert_close(gaussian_log_prob(x, mean, std), expected)


def test_gate_targets_are_the_hand_computed_responsibilities():
    action = torch.tensor([[0.5]])
    mean, std = torch.tensor([[[0.0], [1.0]]]), torch.tensor([[[1.0], [0.5]]])
    gate = torch.tensor([[0.3, 0.7]])
    n0 = math.exp(-0.5 * 0.5 ** 2) / math.sqrt(2 * math.pi)
    n1 = math.exp(-0.5 * (0.5 / 0.5) ** 2) / (0.5 * math.sqrt(2 * math.pi))
    expected = torch.tensor([[0.3 * n0, 0.7 * n1]]) / (0.3 * n0 + 0.7 * n1)
    torch.testing.assert_close(vdd_responsibilities(action, mean, std, gate.log()), expected)


def test_each_vdd_loss_trains_exactly_its_own_parameters():
    teacher = small_policy()
    policy = VDDPolicy.from_teacher(teacher, d_model=32, n_layers=1, n_heads=2, gate_hidden=16, n_experts=3)
    td = vdd_pipeline(teacher, policy)(TensorDict({"observation": torch.randn(6, 2, 4) * 0.1,
                                                   "action": torch.randn(6, 8, 2) * 0.01}, [6]))
    losses = VDDLoss(teacher, (1, 4))(td)
    gate = set(map(id, policy.net.gate_parameters()))
    for name, loss in losses.items():
        grads = torch.autograd.grad(loss, list(policy.net.parameters()), allow_unused=True, retain_graph=True)
        for (pname, p), g in zip(policy.net.named_parameters(), grads):
            reached = g is not None and g.abs().sum() > 0
            should = (id(p) in gate) == (name == "loss_gate")
            assert reached == should, (name, pname)
    assert all(p.grad is None for p in teacher.parameters())


@pytest.mark.parametrize("t", [1, 4])
def test_one_component_fits_the_teachers_smoothed_gaussian(t):
    # K = 1: the objective is E_N[log p_t] + H(N), maximised by the data smoothed at level t,
    # N(m, s^2 + (1 - ab_t) / ab_t)
    m, s = 0.4, 0.2
    teacher = GaussianTeacher(m, s)
    loss = VDDLoss(teacher, (t, t + 1), n_samples=64)
    mean = torch.zeros(16, 1, 4, 2, requires_grad=True)
    log_std = torch.zeros(16, 1, 4, 2, requires_grad=True)
    optimizer = torch.optim.Adam([mean, log_std], lr=0.05)
    torch.manual_seed(0)
    for _ in range(400):
        value = loss.expert_loss(torch.zeros(16, 2, 4), mean, log_std.exp(), torch.zeros(16, 1))
        optimizer.zero_grad()
        value.backward()
        optimizer.step()
    ab = float(teacher.schedule.alpha_bar(torch.tensor(t)))
    torch.testing.assert_close(mean.mean().item(), m, atol=0.02, rtol=0)
    torch.testing.assert_close(log_std.exp().mean().item(), math.sqrt(s ** 2 + (1 - ab) / ab), atol=0.02, rtol=0.05)


NETS = {"own": dict(d_model=32, n_layers=1, n_heads=2, gate_hidden=16),
        "trunk": dict(rank=2, gate_hidden=16, n_experts=4)}


@pytest.mark.parametrize("backbone", sorted(NETS))
def test_vdd_policy_follows_its_gate_and_survives_a_checkpoint(tmp_path, backbone):
    teacher = small_policy()
    policy = VDDPolicy.from_teacher(teacher, "argmax", backbone, **NETS[backbone])
    obs = torch.randn(5, 2, 4) * 0.1
    mean, _, log_gate = policy.net(policy.obs_normalizer.normalize(obs))
    best = mean[torch.arange(5), log_gate.argmax(-1)].clamp(-1, 1)
    torch.testing.assert_close(policy.sample_chunk(obs), policy.action_normalizer.unnormalize(best))
    index, weight = policy.route(obs)  # routing diagnostics: the gate's mode
    assert torch.equal(index[:, 0], log_gate.argmax(-1)) and torch.equal(weight, torch.ones(5, 1))
    save_checkpoint(tmp_path / "vdd.pt", policy, kind="vdd")
    loaded, _ = load_checkpoint(tmp_path / "vdd.pt")
    torch.testing.assert_close(loaded.sample_chunk(obs), policy.sample_chunk(obs))
    loaded.gate = "sample"
    draws = {tuple(loaded.sample_chunk(obs[:1], generator=torch.Generator().manual_seed(i)).flatten().tolist())
             for i in range(30)}
    assert len(draws) > 1  # sampling the gate reaches more than one component
    with pytest.raises(ValueError, match="gate"):
        VDDPolicy.from_teacher(teacher, "top2")
    with pytest.raises(ValueError, match="backbone"):
        VDDPolicy.from_teacher(teacher, "argmax", "shared")
    with pytest.raises(ValueError, match="observation"):
        policy.sample_chunk(torch.randn(5, 3, 4))
