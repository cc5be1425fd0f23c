import pytest
import torch
from tensordict import TensorDict
from torch import nn

from corde_rl.modules.concept_prior import ConceptPriorNet
from corde_rl.modules.pipeline import make_corde_pipeline
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.nets.router import RouterNet
from corde_rl.objectives.corde import CoRDELoss
from corde_rl.policies import DiffusionPolicy
from corde_rl.policies.corde import CoRDEPolicy

K, C = 4, 3


class ToyEncoder(nn.Module):
    n_concepts = C

    def __init__(self):
        super().__init__()
        self.proj = nn.Linear(8, C)

    def forward(self, observation):
        return torch.softmax(3 * self.proj(observation.flatten(-2)), -1)


def build(lambda_max=2.0):
    teacher = DiffusionPolicy(obs_dim=4, action_dim=2, horizon=8, n_obs_steps=2, n_action_steps=4,
                              num_diffusion_steps=16,
                              denoiser={"kind": "transformer", "d_model": 32, "n_layers": 1, "n_heads": 2})
    teacher.set_normalizers(torch.randn(100, 4), torch.randn(100, 2))
    prior = ConceptPriorNet(ToyEncoder(), n_concepts=C, n_experts=K, init_noise=0.5)
    experts = LoRAExperts(teacher.denoiser, n_experts=K, rank=2, init_b_std=0.02)
    router = RouterNet(obs_dim=4, n_obs_steps=2, n_experts=K, hidden=16)
    policy = CoRDEPolicy(teacher=teacher, experts=experts, concept_prior=prior, router=router)
    return teacher, prior, experts, router, make_corde_pipeline(policy, lambda_max=lambda_max)


def policy_of(teacher, prior, experts, router):
    return CoRDEPolicy(teacher=teacher, experts=experts, concept_prior=prior, router=router)


def batch(b=6):
    return TensorDict({"observation": torch.randn(b, 2, 4), "action": torch.randn(b, 8, 2)}, [b])


def test_key_contract_shapes_and_simplex():
    *_, pipe = build()
    td = pipe(batch())
    shapes = {"concept_probs": (6, C), "concept_confidence": (6,), "struct_prior": (6, K),
              "router_logits": (6, K), "router_probs": (6, K), "timestep": (6,), "noisy_action": (6, 8, 2),
              "teacher_eps": (6, 8, 2), "expert_eps": (6, K, 8, 2), "log_evidence": (6, K),
              "responsibility": (6, K), "guidance_lambda": (6,)}
    for key, shape in shapes.items():
        assert tuple(td[key].shape) == shape, key
    for key in ("concept_probs", "struct_prior", "router_probs", "responsibility"):
        assert torch.allclose(td[key].sum(-1), torch.ones(6), atol=1e-5), key
    assert torch.allclose(td["guidance_lambda"], 2.0 * td["concept_confidence"])


def test_gradient_flow():
    teacher, prior, experts, router, pipe = build()
    loss = CoRDELoss()(pipe(batch()))
    loss["loss_expert"].backward(retain_graph=True)
    assert all(p.grad is None or p.grad.abs().sum() == 0 for p in router.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in experts.lora_parameters())
    for p in experts.lora_parameters():
        p.grad = None
    loss["loss_router"].backward()
    assert all(p.grad is not None for p in router.parameters())
    assert all(p.grad is None for p in experts.lora_parameters())
    frozen = list(teacher.parameters()) + [p for n, p in experts.named_parameters() if "lora" not in n]
    assert all(p.grad is None for p in frozen) and all(not p.requires_grad for p in prior.encoder.parameters())


def test_router_loss_is_kl_and_expert_loss_is_weighted_mse():
    q = torch.tensor([[0.7, 0.3], [0.5, 0.5]])
    logits = torch.tensor([[0.0, 1.0], [2.0, 0.0]])
    expert = torch.stack([torch.zeros(2, 3), torch.ones(2, 3)], 1)
    td = TensorDict({"responsibility": q, "expert_eps": expert, "teacher_eps": torch.zeros(2, 3),
                     "router_logits": logits}, [2])
    out = CoRDELoss()(td)
    log_p = torch.log_softmax(logits, -1)
    assert torch.allclose(out["loss_router"], (q * (q.log() - log_p)).sum(-1).mean())
    assert torch.allclose(out["loss_expert"], torch.tensor((0.3 + 0.5) / 2))


def test_bad_settings_fail_at_construction():
    teacher, prior, experts, router, _ = build()
    with pytest.raises(ValueError, match="lambda_max must be >= 0"):
        make_corde_pipeline(policy_of(teacher, prior, experts, router), lambda_max=-1.0)
    with pytest.raises(ValueError, match=r"encoder has C=3 concepts but P_CE was given C=5"):
        ConceptPriorNet(ToyEncoder(), n_concepts=5, n_experts=K)
    with pytest.raises(ValueError, match="K=4 experts but the ensemble has K=2"):
        policy_of(teacher, prior, LoRAExperts(teacher.denoiser, n_experts=2, rank=2), router)


def test_truncated_snr_weighting_counts_high_noise_errors_as_clean_sample_errors():
    from corde_rl.diffusion import NoiseSchedule
    schedule = NoiseSchedule(64)
    t = torch.tensor([5, 50])
    q = torch.tensor([[1.0, 0.0], [0.25, 0.75]])
    expert = torch.randn(2, 2, 8, 2)
    teacher = torch.randn(2, 8, 2)
    td = TensorDict({"responsibility": q, "expert_eps": expert, "teacher_eps": teacher,
                     "router_logits": torch.zeros(2, 2), "timestep": t}, [2])
    ab = schedule.alpha_bar(t)
    weight = torch.clamp((1 - ab) / ab, min=1.0)
    assert weight[0] == 1.0 and weight[1] > 5  # low noise: plain epsilon error; high noise: x0 error
    err = (expert - teacher[:, None]).pow(2).mean((-1, -2))
    want = (weight * (q * err).sum(-1)).mean()
    got = CoRDELoss(weighting="truncated_snr", schedule=schedule)(td)["loss_expert"]
    assert torch.allclose(got, want)
    with pytest.raises(ValueError, match="schedule"):
        CoRDELoss(weighting="truncated_snr")


class _Batches:
    def sample(self):
        return batch(16)


@pytest.mark.parametrize("warmup", [0, 5])
def test_p_ce_is_held_during_the_warm_up_and_learnt_after(warmup):
    from corde_rl.modules.mapping_step import MappingUpdate
    from corde_rl.training.corde import train_corde
    torch.manual_seed(0)
    teacher, prior, experts, router, pipe = build()
    start = prior.mapping.clone()
    b_start = [layer.lora_b.detach().clone() for layer in experts.lora_layers]
    train_corde(pipe, CoRDELoss(), policy=policy_of(teacher, prior, experts, router), buffer=_Batches(), steps=5,
                hooks=[MappingUpdate(prior, warmup=warmup)], progress=False)
    assert torch.allclose(prior.mapping.sum(-1), torch.ones(C))
    assert torch.equal(prior.mapping, start) == (warmup == 5)
    assert any(not torch.equal(layer.lora_b, b0) for layer, b0 in zip(experts.lora_layers, b_start))  # experts moved


def test_building_the_pipeline_leaves_the_callers_teacher_trainable_and_in_its_mode():
    teacher, prior, experts, router, pipe = build()
    teacher.train()
    pipe(batch())
    pipe.train()
    assert teacher.training and all(p.requires_grad for p in teacher.parameters())
