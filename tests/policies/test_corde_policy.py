import pytest
import torch

from corde_rl.policies.corde import CoRDEPolicy
from tests.corde.test_pipeline import build


def policy(**kw):
    teacher, prior, experts, router, _ = build()
    return CoRDEPolicy(teacher, experts, router, prior, **kw)


def test_beta_zero_routes_by_the_router_and_large_beta_by_the_prior():
    torch.manual_seed(1)
    obs = torch.randn(16, 2, 4)
    p = policy(beta=0.0, top_k=2)
    index, weights = p.route(obs)
    probs = torch.softmax(p.router(p.teacher.obs_normalizer.normalize(obs)), -1)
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
    teacher, experts, router, prior = p.teacher, p.experts, p.router, p.prior
    merged = CoRDEPolicy(teacher, experts, router, prior, top_k=1, merged=True)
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
    prior = ConceptPriorNet(OracleConcepts((-0.5, 0.5), coordinate=3), 3, experts.n_experts, init_noise=1.0)
    p = CoRDEPolicy(teacher, experts, router, prior, merged=True).eval()
    obs = torch.randn(3, p.n_obs_steps, 4)
    before = p.sample_chunk(obs, nfe=2, generator=torch.Generator().manual_seed(0))
    save_checkpoint(tmp_path / "corde.pt", p, "corde")
    loaded, payload = load_checkpoint(tmp_path / "corde.pt")
    after = loaded.eval().sample_chunk(obs, nfe=2, generator=torch.Generator().manual_seed(0))
    assert payload["kind"] == "corde" and loaded.merged and torch.allclose(before, after, atol=1e-5)
