"""The paper's ablations and the evidence-only Distill-MoE: what each switch changes, and only that."""
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential

from corde_rl.modules.concept_prior import ConceptPriorNet
from corde_rl.modules.experts import LoRAExpertEnsemble
from corde_rl.modules.routing import EvidenceScorer, PosteriorFuser, PosteriorNet, Router
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.nets.router import RouterNet
from corde_rl.objectives.corde import CoRDELoss
from corde_rl.policies import DiffusionPolicy
from tests.corde.test_pipeline import ToyEncoder


def test_fixed_lambda_ignores_the_concept_confidence():
    log_ev = torch.log_softmax(torch.randn(5, 4), -1)
    prior = torch.softmax(torch.randn(5, 4), -1)
    gamma = torch.rand(5)
    _, lam_conf = PosteriorNet(3.0, "confidence")(log_ev, prior, gamma)
    q_fixed, lam_fixed = PosteriorNet(3.0, "fixed")(log_ev, prior, gamma)
    torch.testing.assert_close(lam_conf, 3.0 * gamma)
    torch.testing.assert_close(lam_fixed, torch.full((5,), 3.0))
    # the fixed-lambda posterior is the closed form at lambda = 3 for every row
    expected = torch.softmax((log_ev + 3.0 * torch.log(prior)) / 4.0, -1)
    torch.testing.assert_close(q_fixed, expected)
    with pytest.raises(ValueError, match="lambda_mode"):
        PosteriorNet(1.0, "adaptive")


def test_identity_mapping_with_zero_eta_never_moves():
    encoder = ToyEncoder()
    encoder.n_concepts = 4
    encoder.proj = torch.nn.Linear(8, 4)
    prior = ConceptPriorNet(encoder, n_concepts=4, n_experts=4, mapping_init="identity")
    counts = torch.rand(4, 4) * 10
    prior.update_mapping(counts, alpha=0.1, eta=0.0)
    torch.testing.assert_close(prior.mapping, torch.eye(4))
    prior.update_mapping(counts, alpha=0.1, eta=0.5)
    assert not torch.allclose(prior.mapping, torch.eye(4))  # the same call with eta > 0 does move it


def _router_td(b=5, k=3):
    logits = torch.randn(b, k, requires_grad=True)
    expert_eps = torch.randn(b, k, 4, 2, requires_grad=True)
    td = TensorDict({"responsibility": torch.softmax(torch.randn(b, k), -1), "expert_eps": expert_eps,
                     "teacher_eps": torch.randn(b, 4, 2), "router_logits": logits}, [b])
    return td, logits, expert_eps


def test_router_trained_through_the_mixture_score_loss():
    td, logits, expert_eps = _router_td()
    losses = CoRDELoss(router_target="score")(td)
    mixture = (torch.softmax(logits, -1)[..., None, None] * expert_eps).sum(1)
    expected = (mixture - td["teacher_eps"]).pow(2).flatten(1).mean(-1).mean()
    torch.testing.assert_close(losses["loss_router"], expected)
    # the router term reaches the router only; the expert term is the same as with KL supervision
    assert torch.autograd.grad(losses["loss_router"], expert_eps, allow_unused=True, retain_graph=True)[0] is None
    assert torch.autograd.grad(losses["loss_router"], logits)[0].abs().sum() > 0
    torch.testing.assert_close(losses["loss_expert"], CoRDELoss()(td)["loss_expert"])
    with pytest.raises(ValueError, match="router_target"):
        CoRDELoss(router_target="none")


def _bimodal_fit(init_b_std: float, lambda_max: float, steps: int = 60, k: int = 2,
                 target: str = "bimodal") -> torch.Tensor:
    """Experts fit a target that is +1 for half the samples and -1 for the rest, for the same inputs
    (two modes no input tells apart), or (``target="teacher"``) the frozen trunk's own output, the
    paper's plain score matching; returns the experts' mean outputs at the end [K]."""
    torch.manual_seed(0)
    teacher = DiffusionPolicy(obs_dim=4, action_dim=2, horizon=8, n_obs_steps=2, n_action_steps=4,
                              num_diffusion_steps=16,
                              denoiser={"kind": "transformer", "d_model": 32, "n_layers": 1, "n_heads": 2})
    experts = LoRAExperts(teacher.denoiser, n_experts=k, rank=2, init_b_std=init_b_std)
    router = RouterNet(obs_dim=4, n_obs_steps=2, n_experts=k, hidden=16)
    step = TensorDictSequential(Router(router, in_keys=("obs_norm",)), LoRAExpertEnsemble(experts),
                                EvidenceScorer(0.1), PosteriorFuser(lambda_max))
    loss_module = CoRDELoss()
    optimizer = torch.optim.Adam(list(experts.lora_parameters()) + list(router.parameters()), lr=1e-2)
    b = 32
    fixed = dict(noisy_action=torch.zeros(b, 8, 2), obs_norm=torch.zeros(b, 2, 4), timestep=torch.full((b,), 3))
    sign = torch.where(torch.arange(b) % 2 == 0, 1.0, -1.0)
    with torch.no_grad():  # the trunk's output as the LoRA path computes it (bit-exact at B = 0)
        own = experts(fixed["noisy_action"], fixed["obs_norm"], fixed["timestep"])[:, 0]
    goal = sign[:, None, None].expand(b, 8, 2) if target == "bimodal" else own
    for _ in range(steps):
        td = TensorDict(fixed | {"teacher_eps": goal,
                                 "struct_prior": torch.full((b, k), 1.0 / k), "concept_confidence": torch.ones(b)}, [b])
        losses = loss_module(step(td))
        optimizer.zero_grad()
        (losses["loss_expert"] + losses["loss_router"]).backward()
        optimizer.step()
    with torch.no_grad():
        return experts(fixed["noisy_action"][:1], fixed["obs_norm"][:1], fixed["timestep"][:1])[0].mean((-1, -2))


def test_evidence_only_experts_split_a_bimodal_target():
    split = _bimodal_fit(init_b_std=0.02, lambda_max=0.0)
    assert (split.max() - split.min()) > 1.0, split  # one expert on each mode (the modes are 2 apart)
    assert split.max() > 0.5 and split.min() < -0.5, split


def test_zero_init_experts_never_leave_the_teacher_under_plain_score_matching():
    # B = 0 and the teacher as the target: the error and so every LoRA gradient is exactly 0, which is
    # why evidence-only needs a random B (the bimodal target above moves even B = 0 experts apart,
    # through their different random A)
    same = _bimodal_fit(init_b_std=0.0, lambda_max=0.0, target="teacher")
    assert (same.max() - same.min()).abs() < 1e-7, same


def test_a_strong_uniform_prior_averages_the_modes_instead():
    averaged = _bimodal_fit(init_b_std=0.02, lambda_max=1e4)
    assert averaged.abs().max() < 0.3, averaged  # q* ~ uniform: each expert regresses to the mean, 0
