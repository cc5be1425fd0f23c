"""The one-call planner: the TensorDict pipeline's plans, on plain tensors."""
import pytest
import torch
from tensordict import TensorDict

from corde_rl.policies.actor import make_actor
from corde_rl.policies.chunked import ChunkedActor
from corde_rl.policies.corde import CoRDEPolicy
from corde_rl.policies.one_call import OneCallPlanner
from tests.corde.test_pipeline import build


def policy(**kw):
    teacher, prior, experts, router, _ = build()
    return CoRDEPolicy(teacher=teacher, experts=experts, concept_prior=prior, router=router, **kw).eval()


SCHEMES = [dict(fresh_start=0.8, warm_start=0.2), dict(warm_start=0.3), dict(fresh_start=0.5, refine_start=0.3),
           dict(fresh_start=0.8, warm_start=0.2, fresh_nfe=2, sampler="ancestral")]


@pytest.mark.parametrize("merged", [True, False])
@pytest.mark.parametrize("scheme", SCHEMES, ids=["fresh+warm", "from noise", "refined", "2-call fresh"])
def test_one_call_plans_are_the_pipelines_plans(scheme, merged):
    torch.manual_seed(0)
    p = policy(merged=merged)
    obs, warm, held = torch.randn(24, 2, 4), torch.randn(24, 8, 2) * 0.5, torch.randn(24, 8, 2)
    scheme = {"sampler": "ddim"} | scheme
    fast = p.make_planner(nfe=1, **scheme)
    slow = p.make_planner(nfe=1, one_call=False, **scheme)
    assert isinstance(fast, OneCallPlanner) and not isinstance(slow, OneCallPlanner)
    assert len(set(p.route(obs)[0][:, 0].tolist())) > 1  # rows on several experts
    inputs = [{}, {"plan_noise": held}] + ([{"warm_chunk": warm}] if "warm_start" in scheme else [])
    for extra in inputs:
        plans = []
        for planner in (fast, slow):
            planner_seed = [m for m in planner.modules() if hasattr(m, "manual_seed")]
            for m in planner_seed:
                m.manual_seed(7)
            warm_start = scheme.get("warm_start")
            for m in planner_seed:
                m.warm_start = warm_start
            plans.append(planner(TensorDict({"observation": obs, **extra}, [24]))["action_plan"])
        torch.testing.assert_close(plans[0], plans[1], rtol=0, atol=3e-5)
        assert plans[0].std() > 0.01


def test_the_actor_runs_the_one_call_planner_on_tensors_with_the_same_actions():
    torch.manual_seed(1)
    p = policy(merged=True)
    obs = torch.randn(12, 2, 4)
    actions = []
    for one_call in (True, False):
        planner = p.make_planner(nfe=1, sampler="ddim", fresh_start=0.8, one_call=one_call)
        actor = ChunkedActor(planner, n_action_steps=4, horizon=8, action_dim=2, warm_start=0.2)
        actor.manual_seed(3)
        td = TensorDict({"observation": obs, "is_init": torch.ones(12, 1, dtype=torch.bool),
                         "action_chunk": torch.zeros(12, 8, 2), "chunk_step": torch.zeros(12, dtype=torch.long)}, [12])
        out = []
        for step in range(9):  # a fresh plan, then two warm replans
            td = actor(td)
            out.append(td["action"].clone())
            td.set("is_init", torch.zeros(12, 1, dtype=torch.bool)).set("observation", obs + 0.1 * (step + 1))
        actions.append(torch.stack(out))
    assert isinstance(make_actor(p, 4, nfe=1).planner, OneCallPlanner)
    torch.testing.assert_close(actions[0], actions[1], rtol=0, atol=1e-5)


def test_other_schemes_and_swapped_modules_keep_the_pipeline():
    p = policy(top_k=2)
    assert not isinstance(p.make_planner(nfe=1), OneCallPlanner)
    p = policy()
    assert not isinstance(p.make_planner(nfe=2), OneCallPlanner)
    with pytest.raises(ValueError, match="top-1"):
        OneCallPlanner(policy(top_k=2))
    fast = p.make_planner(nfe=1, fresh_start=0.8)
    with pytest.raises(ValueError, match="warm_start=None"):
        fast(TensorDict({"observation": torch.randn(2, 2, 4), "warm_chunk": torch.zeros(2, 8, 2)}, [2]))


@pytest.mark.parametrize("one_call", [True, False])
def test_fresh_nfe_calls_the_network_that_often_for_a_fresh_plan_and_once_for_a_warm_replan(one_call):
    p = policy(merged=True)
    calls = []
    hook = p.experts.trunk.register_forward_hook(lambda *_: calls.append(1))
    planner = p.make_planner(nfe=1, fresh_nfe=2, sampler="ancestral", fresh_start=0.8, warm_start=0.2,
                             one_call=one_call)
    obs = torch.randn(3, 2, 4)
    fresh = planner(TensorDict({"observation": obs}, [3]))["action_plan"]
    assert len(calls) == 2
    planner(TensorDict({"observation": obs, "warm_chunk": fresh}, [3]))
    assert len(calls) == 3
    hook.remove()
    # the middle step of an ancestral chain adds noise: two seeds, two plans from one noise
    held = torch.randn(3, 8, 2)
    plans = []
    for seed in (0, 1):
        planner.manual_seed(seed) if one_call else [m.manual_seed(seed) for m in planner.modules()
                                                    if hasattr(m, "manual_seed")]
        plans.append(planner(TensorDict({"observation": obs, "plan_noise": held}, [3]))["action_plan"])
    assert (plans[0] - plans[1]).abs().max() > 1e-3
