"""Inference modules: the chunk sampler's settings reach the policy, the refinement call re-noises its own plan."""
import pytest
import torch
from tensordict import TensorDict

from corde_rl.modules import ChunkSampler, ExpertSelector


class RecordingPolicy(torch.nn.Module):
    """sample_chunk returns (call number) everywhere and records its keyword arguments."""

    def __init__(self):
        super().__init__()
        self.calls = []

    def sample_chunk(self, observation, **kwargs):
        self.calls.append(kwargs)
        return torch.full((observation.shape[0], 4, 2), float(len(self.calls)))


def test_refine_start_adds_one_call_from_the_fresh_plan_renoised_to_that_level():
    policy = RecordingPolicy()
    sampler = ChunkSampler(policy, nfe=1, sampler="ddim", fresh_start=0.8, refine_start=0.2)
    sampler.manual_seed(0)
    out = sampler(TensorDict({"observation": torch.zeros(3, 2, 4)}, [3]))
    first, second = policy.calls
    assert first["fresh_start"] == 0.8 and first["warm_chunk"] is None and first["warm_start"] is None
    assert second["warm_start"] == 0.2 and second["nfe"] == 1 and second["fresh_start"] is None
    assert torch.equal(second["warm_chunk"], torch.full((3, 4, 2), 1.0))  # the first plan, to be re-noised
    assert torch.equal(out["action_plan"], torch.full((3, 4, 2), 2.0))
    assert first["generator"] is second["generator"] is not None  # one seeded stream for both calls


def test_without_refinement_one_call_and_a_warm_chunk_needs_a_warm_start():
    policy = RecordingPolicy()
    sampler = ChunkSampler(policy, nfe=2)
    sampler(TensorDict({"observation": torch.zeros(1, 2, 4)}, [1]))
    assert len(policy.calls) == 1 and policy.calls[0]["generator"] is None
    with pytest.raises(ValueError, match="warm_start=None"):
        sampler(TensorDict({"observation": torch.zeros(1, 2, 4), "warm_chunk": torch.zeros(1, 4, 2)}, [1]))
    with pytest.raises(ValueError, match="refine_start must be in"):
        ChunkSampler(policy, refine_start=1.5)


def test_expert_selector_renormalises_the_top_k_of_the_biased_router():
    logits = torch.tensor([[2.0, 1.0, 0.0]])
    prior = torch.tensor([[0.1, 0.1, 0.8]])
    td = ExpertSelector(beta=1.0, top_k=2)(TensorDict({"router_logits": logits, "struct_prior": prior}, [1]))
    probs = torch.softmax(logits + prior.log(), -1)[0]
    top = probs.topk(2)
    assert td["expert_index"][0].tolist() == top.indices.tolist()
    torch.testing.assert_close(td["expert_weights"][0], top.values / top.values.sum())
