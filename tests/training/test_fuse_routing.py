"""Fused routing: one small net learns the exact rule h_psi + beta log p_struct; the one-call planner routes by it."""
import pytest
import torch
from tensordict import TensorDict

from corde_rl.config.schema import DistillConfig
from corde_rl.nets.router import RouterNet
from corde_rl.policies.corde import CoRDEPolicy
from corde_rl.training.fuse_routing import fuse_routing, routing_agreement
from tests.corde.test_pipeline import build


class Windows:
    """A replay buffer's ``sample()`` of observation windows (a fixed pool, as demos are)."""

    def __init__(self, pool: torch.Tensor, batch: int = 128):
        self.pool, self.batch = pool, batch
        self.generator = torch.Generator().manual_seed(0)

    def sample(self):
        rows = torch.randint(len(self.pool), (self.batch,), generator=self.generator)
        return TensorDict({"observation": self.pool[rows]}, [self.batch])


def policy(beta):
    torch.manual_seed(3)
    teacher, prior, experts, router, _ = build()
    return CoRDEPolicy(teacher=teacher, experts=experts, concept_prior=prior, router=router, beta=beta,
                       merged=True).eval()


def test_the_fused_router_learns_the_exact_rule_that_the_router_alone_misses():
    p = policy(beta=3.0)
    buffer = Windows(torch.randn(4000, 2, 4))
    p.fused_router = p.router_net  # before fusion: the router alone, without beta log p_struct
    before = routing_agreement(p, torch.randn(2000, 2, 4))
    report = fuse_routing(p, buffer, steps=600, lr=3e-3)
    after = routing_agreement(p, torch.randn(2000, 2, 4))  # fresh windows, none trained on
    assert before["agreement"] < 0.8  # the prior moves the choice away from the router's on many rows
    assert after["agreement"] > 0.9 and after["kl"] < before["kl"] / 3
    assert report["fuse_steps"] == 600 and abs(report["fuse_agreement"] - after["agreement"]) < 0.05
    assert p.fused_router is not p.router_net and not any(q.requires_grad for q in p.fused_router.parameters())


def test_the_one_call_planner_routes_by_the_fused_router_and_plans_as_the_routed_sampler():
    p = policy(beta=1.0)
    p.fused_router = RouterNet(obs_dim=4, n_obs_steps=2, n_experts=p.experts.n_experts, hidden=16).eval()
    obs, noise = torch.randn(32, 2, 4), torch.randn(32, 8, 2)
    index, weights = p.route_fused(obs)
    exact = p.route(obs)[0]
    assert len(set(index[:, 0].tolist())) > 1 and not torch.equal(index, exact)  # another choice on some rows
    planner = p.make_planner(nfe=1, sampler="ddim", fresh_start=0.8)
    assert planner.fused and not p.make_planner(nfe=1, sampler="ddim", fused=False).fused
    plan = planner.plan(obs, None, noise)
    routed = p.sample_routed(obs, index, weights, nfe=1, sampler="ddim", fresh_start=0.8, noise=noise)
    torch.testing.assert_close(plan, routed, rtol=0, atol=1e-5)
    with pytest.raises(ValueError, match="one-call planner only"):
        p.make_planner(nfe=2, fused=True)


def test_a_fused_router_survives_the_checkpoint(tmp_path):
    from corde_rl.concepts.reference import OracleConcepts
    from corde_rl.modules.concept_prior import ConceptPriorNet
    from corde_rl.utils.checkpoint import load_checkpoint, save_checkpoint

    teacher, _, experts, router, _ = build()
    prior = ConceptPriorNet(OracleConcepts((-0.5, 0.5), coordinate=3), n_concepts=3, n_experts=experts.n_experts)
    p = CoRDEPolicy(teacher=teacher, experts=experts, concept_prior=prior, router=router, merged=True).eval()
    p.fused_router = RouterNet(obs_dim=4, n_obs_steps=2, n_experts=experts.n_experts, hidden=8).eval()
    save_checkpoint(tmp_path / "corde.pt", p, kind="corde")
    loaded = load_checkpoint(tmp_path / "corde.pt")[0].eval()
    obs = torch.randn(16, 2, 4)
    assert torch.equal(loaded.route_fused(obs)[0], p.route_fused(obs)[0])
    assert loaded.fused_router.hparams["hidden"] == 8


def test_fusion_is_keyed_only_when_set_and_checked():
    assert "fuse_steps" not in DistillConfig().cache_key()  # the artefacts of before keep their keys
    assert DistillConfig(fuse_steps=500).cache_key()["fuse_steps"] == 500
    with pytest.raises(ValueError, match="fuse_steps"):
        DistillConfig(fuse_steps=-1).check()
    with pytest.raises(ValueError, match="top_k=1"):
        DistillConfig(fuse_steps=10, top_k=2).check()
    with pytest.raises(ValueError, match="needs a policy with a fused_router"):
        policy(beta=1.0).make_planner(nfe=1, fused=True)
