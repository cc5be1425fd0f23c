import pytest
import torch

from corde_rl.corde.evidence import log_evidence
from corde_rl.corde.mapping import mapping_target, mapping_update, soft_counts


def test_mapping_update_equals_hand_computation():
    concept_probs = torch.tensor([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    responsibility = torch.tensor([[0.9, 0.1, 0.0], [0.2, 0.2, 0.6], [0.0, 0.5, 0.5]])
    counts = soft_counts(concept_probs, responsibility)
    # N[0] = 1*(.9,.1,0) + .5*(.2,.2,.6) = (1.0, .2, .3); N[1] = .5*(.2,.2,.6) + (0,.5,.5) = (.1,.6,.8)
    assert torch.allclose(counts, torch.tensor([[1.0, 0.2, 0.3], [0.1, 0.6, 0.8]]))
    target = mapping_target(counts, alpha=0.5)
    assert torch.allclose(target[0], torch.tensor([1.5, 0.7, 0.8]) / 3.0)
    mapping = torch.full((2, 3), 1 / 3)
    new = mapping_update(mapping, counts, alpha=0.5, eta=0.1)
    assert torch.allclose(new, 0.9 * mapping + 0.1 * target)
    assert torch.allclose(new.sum(-1), torch.ones(2)) and (new > 0).all()


def test_counts_are_additive_over_shards():
    torch.manual_seed(0)
    cp = torch.softmax(torch.randn(64, 4), -1)
    q = torch.softmax(torch.randn(64, 8), -1)
    whole = soft_counts(cp, q)
    shards = sum(soft_counts(cp[i::4], q[i::4]) for i in range(4))  # what all_reduce(SUM) computes
    assert torch.allclose(whole, shards, atol=1e-6)


def test_evidence_prefers_the_expert_closest_to_the_teacher():
    teacher = torch.zeros(2, 4, 2)
    experts = torch.stack([torch.full((2, 4, 2), v) for v in (0.0, 0.5, 1.0)], dim=1)
    router = torch.full((2, 3), 1 / 3)
    log_r = log_evidence(teacher, experts, router_probs=router, temperature=0.25)
    # errors 0, .25, 1 per entry -> logits 0, -1, -4
    want = torch.log_softmax(torch.tensor([0.0, -1.0, -4.0]), -1)
    assert torch.allclose(log_r[0], want, atol=1e-6)
    # the router's probabilities multiply in
    biased = log_evidence(teacher, experts, router_probs=torch.tensor([[0.1, 0.1, 0.8]] * 2), temperature=0.25)
    assert torch.allclose(biased[0], torch.log_softmax(want + torch.log(torch.tensor([0.1, 0.1, 0.8])), -1))


def test_relative_evidence_is_scale_free_and_ranks_experts_by_error():
    teacher = torch.zeros(3, 4, 2)
    expert = torch.randn(3, 5, 4, 2)
    router = torch.full((3, 5), 0.2)
    small = log_evidence(teacher, 1e-3 * expert, router_probs=router, temperature=0.1, relative=True)
    large = log_evidence(teacher, expert, router_probs=router, temperature=0.1, relative=True)
    assert torch.allclose(small, large, atol=1e-5)  # only error ratios matter
    err = expert.pow(2).flatten(2).mean(-1)
    assert torch.equal(large.argmax(-1), err.argmin(-1))
    absolute = log_evidence(teacher, 1e-3 * expert, router_probs=router, temperature=0.1)
    assert torch.allclose(absolute, torch.full_like(absolute, -torch.log(torch.tensor(5.0))), atol=1e-4)


def test_score_unit_evidence_is_the_papers_squared_score_difference():
    from corde_rl.diffusion import NoiseSchedule
    from corde_rl.modules.routing import EvidenceScorer
    from tensordict import TensorDict

    torch.manual_seed(0)
    schedule = NoiseSchedule(64)
    b, k, h, a = 5, 3, 4, 2
    teacher, experts = torch.randn(b, h, a), torch.randn(b, k, h, a)
    router = torch.softmax(torch.randn(b, k), -1)
    t = torch.tensor([1, 10, 30, 50, 63])
    td = TensorDict({"teacher_eps": teacher, "expert_eps": experts, "router_probs": router, "timestep": t}, [b])
    got = EvidenceScorer(temperature=1.0, score_schedule=schedule)(td)["log_evidence"]
    sigma = (1 - schedule.alpha_bar(t)).sqrt().reshape(b, 1, 1, 1)
    score_gap = ((-experts / sigma) - (-teacher[:, None] / sigma)).pow(2).sum((-1, -2))  # ||u_T - u_z||^2
    want = torch.log_softmax(router.log() - score_gap, -1)
    torch.testing.assert_close(got, want)
    with pytest.raises(ValueError, match="scale-free"):
        EvidenceScorer(relative=True, score_schedule=schedule)
