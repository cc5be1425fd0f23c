import pytest
import torch

from corde_rl.modules.mapping_step import MappingUpdate
from corde_rl.modules.pipeline import make_corde_pipeline
from corde_rl.objectives.corde import CoRDELoss
from corde_rl.policies.expansion import add_experts, grown_mapping
from corde_rl.training.corde import train_corde
from tests.corde.test_pipeline import K, batch, build, policy_of


class OneBatch:
    def __init__(self, td):
        self.td = td

    def sample(self):
        return self.td.clone()


def inputs(b=5):
    return torch.randn(b, 8, 2), torch.randn(b, 2, 4), torch.randint(0, 16, (b,))


def test_grown_policy_keeps_the_old_experts_router_and_prior_and_adds_teacher_copies():
    teacher, prior, experts, router, _ = build()
    old = policy_of(teacher, prior, experts, router)
    grown = add_experts(old, 2, generator=torch.Generator().manual_seed(0))
    x = inputs()
    with torch.no_grad():
        before, after = old.experts(*x), grown.experts(*x)
        trunk = teacher.denoiser(*x)
        obs = torch.randn(7, 2, 4)
        old_logits, new_logits = old.router_net(obs), grown.router_net(obs)
    assert grown.experts.n_experts == K + 2 and after.shape[1] == K + 2
    torch.testing.assert_close(after[:, :K], before)  # old experts: the same predictions
    for z in (K, K + 1):  # new experts start as the teacher (B = 0)
        torch.testing.assert_close(after[:, z], trunk)
    torch.testing.assert_close(new_logits[:, :K], old_logits)
    assert torch.allclose(new_logits[:, K:], old.router_net.net[-1].bias.mean().expand(7, 2))
    mapping = grown.prior.mapping
    torch.testing.assert_close(mapping.sum(-1), torch.ones(mapping.shape[0]))
    torch.testing.assert_close(mapping[:, :K], prior.mapping * (1 - 2 / (K + 2)))  # default new mass K'/(K+K')
    assert experts.n_experts == K and prior.mapping.shape[1] == K  # the old policy is untouched


def test_grown_mapping_tells_the_new_experts_apart_and_checks_its_settings():
    mapping = torch.softmax(torch.randn(6, 3), -1)
    grown = grown_mapping(mapping, 3, new_mass=0.4, new_peak=0.8, generator=torch.Generator().manual_seed(1))
    block = grown[:, 3:] / 0.4
    assert torch.allclose(block.max(-1).values, torch.full((6,), 0.8))
    assert len(set(block.argmax(-1).tolist())) == 3  # each new expert is some concept's favourite
    with pytest.raises(ValueError, match="new_mass"):
        grown_mapping(mapping, 2, new_mass=1.0, new_peak=0.8)
    with pytest.raises(ValueError, match="new_peak"):
        grown_mapping(mapping, 2, new_mass=0.3, new_peak=0.4)
    with pytest.raises(ValueError, match="K'"):
        add_experts(policy_of(*build()[:4]), 0)


def test_training_with_frozen_experts_moves_only_the_new_ones():
    teacher, prior, experts, router, _ = build()
    grown = add_experts(policy_of(teacher, prior, experts, router), 2, generator=torch.Generator().manual_seed(0))
    old_a = [layer.lora_a.detach().clone() for layer in grown.experts.lora_layers]
    old_b = [layer.lora_b.detach().clone() for layer in grown.experts.lora_layers]
    pipeline = make_corde_pipeline(grown, lambda_max=2.0)
    train_corde(pipeline, CoRDELoss(0.0, "uniform", teacher.schedule), policy=grown, buffer=OneBatch(batch(32)),
                steps=5, lr_experts=1e-2, frozen_experts=K, hooks=[MappingUpdate(grown.prior)], progress=False)
    for layer, a, b in zip(grown.experts.lora_layers, old_a, old_b):
        assert torch.equal(layer.lora_a[:K], a[:K]) and torch.equal(layer.lora_b[:K], b[:K])  # bit-identical
        assert not torch.equal(layer.lora_b[K:], b[K:])  # the new experts learnt
    assert not any(p._backward_hooks for p in grown.experts.lora_parameters())  # masks removed after training
    with pytest.raises(ValueError, match="frozen_experts"):
        train_corde(pipeline, CoRDELoss(0.0, "uniform", teacher.schedule), policy=grown, buffer=OneBatch(batch(4)),
                    steps=1, frozen_experts=K + 2, progress=False)
