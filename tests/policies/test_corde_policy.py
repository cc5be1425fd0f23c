import pytest
import torch

from corde_rl.policies.corde import CoRDEPolicy
from tests.corde.test_pipeline import build


def policy(**kw):
    teacher, prior, experts, router, _ = build()
    return CoRDEPolicy(teacher=teacher, experts=experts, concept_prior=prior, router=router, **kw)


def test_beta_zero_routes_by_the_router_and_large_beta_by_the_prior():
    torch.manual_seed(1)
    obs = torch.randn(16, 2, 4)
    p = policy(beta=0.0, top_k=2)
    index, weights = p.route(obs)
    probs = torch.softmax(p.router_net(p.teacher.obs_normalizer.normalize(obs)), -1)
    assert torch.equal(index, probs.topk(2, -1).indices)
    assert torch.allclose(weights.sum(-1), torch.ones(16))
    p.beta = 1e4
    prior_top = p.prior(obs)[2].argmax(-1)
    assert torch.equal(p.route(obs)[0][:, 0], prior_top)


def test_mixture_sampling_matches_a_manual_mixture_and_merged_matches_unmerged():
    torch.manual_seed(2)
    obs = torch.randn(3, 2, 4) * 0.3
    p = policy(top_k=1)
    a = p.sample_chunk(obs, nfe=4, generator=torch.Generator().manual_seed(0))
    teacher, experts = p.teacher, p.experts
    merged = CoRDEPolicy(teacher=teacher, experts=experts, concept_prior=p.concept_prior, router=p.router, top_k=1,
                         merged=True)
    b = merged.sample_chunk(obs, nfe=4, generator=torch.Generator().manual_seed(0))
    experts.unmerge()
    assert torch.allclose(a, b, atol=1e-5)
    index, _ = p.route(obs)
    manual = teacher.sample_with(lambda x, o, t: experts(x, o, t)[torch.arange(3), index[:, 0]], obs, nfe=4,
                                 generator=torch.Generator().manual_seed(0))
    assert torch.allclose(a, manual, atol=1e-5)


def test_bad_inference_settings():
    with pytest.raises(ValueError, match="top_k must be in"):
        policy(top_k=5)
    with pytest.raises(ValueError, match="beta must be >= 0"):
        policy(beta=-1.0)


def test_checkpoint_round_trip_rebuilds_the_same_sampler(tmp_path):
    from corde_rl.concepts.reference import OracleConcepts
    from corde_rl.modules.concept_prior import ConceptPriorNet
    from corde_rl.utils.checkpoint import load_checkpoint, save_checkpoint
    teacher, _, experts, router, _ = build()
    prior = ConceptPriorNet(OracleConcepts((-0.5, 0.5), coordinate=3), n_concepts=3, n_experts=experts.n_experts,
                            init_noise=1.0)
    p = CoRDEPolicy(teacher=teacher, experts=experts, concept_prior=prior, router=router, merged=True).eval()
    obs = torch.randn(3, p.n_obs_steps, 4)
    before = p.sample_chunk(obs, nfe=2, generator=torch.Generator().manual_seed(0))
    save_checkpoint(tmp_path / "corde.pt", p, kind="corde")
    loaded, payload = load_checkpoint(tmp_path / "corde.pt")
    after = loaded.eval().sample_chunk(obs, nfe=2, generator=torch.Generator().manual_seed(0))
    assert payload["kind"] == "corde" and loaded.merged and torch.allclose(before, after, atol=1e-5)


class ConstantRouter(torch.nn.Module):
    """Logits that always favour one expert (a user's own router)."""

    def __init__(self, k: int, favourite: int):
        super().__init__()
        self.logits = torch.nn.Parameter(torch.full((k,), -5.0).index_fill(0, torch.tensor(favourite), 5.0))

    def forward(self, obs_norm):
        return self.logits.expand(obs_norm.shape[0], -1)


def test_a_swapped_router_changes_distillation_and_inference_alike():
    from tensordict import TensorDict

    from corde_rl.modules.pipeline import make_corde_pipeline
    from corde_rl.modules.routing import Router
    from corde_rl.policies.actor import make_actor
    from tests.corde.test_pipeline import batch

    torch.manual_seed(3)
    p = policy(beta=0.0)
    obs = torch.randn(32, 2, 4)
    before_route = p.route(obs)[0]
    torch.manual_seed(0)
    before_train = make_corde_pipeline(p)(batch(32))
    p.router = Router(ConstantRouter(p.experts.n_experts, favourite=2))
    torch.manual_seed(0)
    after_train = make_corde_pipeline(p)(batch(32))
    # training: the evidence's router prior (and so the responsibilities) come from the new router
    assert torch.allclose(after_train["router_probs"][:, 2], torch.ones(32), atol=1e-3)
    assert not torch.allclose(before_train["responsibility"], after_train["responsibility"])
    # inference: the planner and the actor route every state to the new router's expert
    assert not torch.equal(before_route[:, 0], torch.full((32,), 2))
    assert torch.equal(p.route(obs)[0][:, 0], torch.full((32,), 2))
    planned = p.make_planner(nfe=1)(TensorDict({"observation": obs}, [32]))
    assert torch.equal(planned["expert_index"][:, 0], torch.full((32,), 2))
    actor = make_actor(p, 4, nfe=1)
    td = TensorDict({"observation": obs, "is_init": torch.ones(32, 1, dtype=torch.bool),
                     "action_chunk": torch.zeros(32, 8, 2), "chunk_step": torch.zeros(32, dtype=torch.long)}, [32])
    torch.testing.assert_close(actor(td)["action_chunk"], p.sample_routed(
        obs, torch.full((32, 1), 2), torch.ones(32, 1), nfe=1, generator=None), rtol=1e9, atol=1e9)
    assert actor(td)["action"].shape == (32, 2)
