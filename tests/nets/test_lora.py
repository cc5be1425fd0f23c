import pytest
import torch

from corde_rl.nets import DiffusionTransformer
from corde_rl.nets.lora import BatchedLoRALinear
from corde_rl.nets.lora_experts import LoRAExperts


def trunk():
    return DiffusionTransformer(action_dim=2, obs_dim=4, horizon=8, n_obs_steps=2, d_model=32, n_layers=2, n_heads=4)


def inputs(b=5):
    return torch.randn(b, 8, 2), torch.randn(b, 2, 4), torch.randint(0, 64, (b,))


def test_zero_b_reproduces_the_teacher_exactly():
    teacher = trunk()
    experts = LoRAExperts(teacher, n_experts=3, rank=4)
    x, o, t = inputs()
    out = experts(x, o, t)
    for k in range(3):
        assert torch.equal(out[:, k], teacher(x, o, t)) or torch.allclose(out[:, k], teacher(x, o, t), atol=1e-6)


def test_batched_pass_equals_a_loop_over_single_experts():
    teacher = trunk()
    experts = LoRAExperts(teacher, n_experts=4, rank=3, init_b_std=0.05, lora_mlp=True)
    x, o, t = inputs()
    batched = experts(x, o, t)
    for k in range(4):
        # expert k as an explicit dense model: W_0 + scale * B_k A_k in every adapted layer
        dense = trunk()
        dense.load_state_dict(teacher.state_dict())
        adapted = dict(dense.named_modules())
        for name, module in experts.trunk.named_modules():
            if isinstance(module, BatchedLoRALinear):
                target = adapted[name]
                with torch.no_grad():
                    target.weight += module.delta_weight()[k]
        assert torch.allclose(batched[:, k], dense(x, o, t), atol=1e-5)
    assert not torch.allclose(batched[:, 0], batched[:, 1])


def test_routed_and_merged_paths_equal_the_ensemble():
    experts = LoRAExperts(trunk(), n_experts=4, rank=2, init_b_std=0.05)
    x, o, t = inputs(6)
    full = experts(x, o, t)
    idx = torch.tensor([[0, 3], [1, 2], [2, 2], [3, 0], [1, 1], [0, 2]])
    routed = experts.forward_routed(x, o, t, idx)
    assert torch.allclose(routed, full[torch.arange(6)[:, None], idx], atol=1e-5)
    experts.merge()
    merged = experts.forward_routed(x, o, t, idx[:, :1])
    assert torch.allclose(merged[:, 0], full[torch.arange(6), idx[:, 0]], atol=1e-5)
    seen = []  # merged rows on several experts run sorted by expert: one slice per expert, in each layer
    hook = experts.lora_layers[0].register_forward_pre_hook(lambda m, a: seen.append((m.routing.groups, a[0].shape[0])))
    merged_top2 = experts.forward_routed(x, o, t, idx)
    hook.remove()
    experts.unmerge()
    assert seen == [([(0, 0, 3), (1, 3, 6), (2, 6, 10), (3, 10, 12)], 12)]
    assert experts.routing_state.groups is None  # reset after the pass
    assert torch.allclose(merged_top2, full[torch.arange(6)[:, None], idx], atol=1e-5)


@pytest.mark.parametrize("merged", [False, True])
def test_rows_sharing_one_expert_take_the_single_expert_path_with_the_same_result(merged):
    experts = LoRAExperts(trunk(), n_experts=4, rank=2, init_b_std=0.05, lora_mlp=True)
    x, o, t = inputs(3)
    full = experts(x, o, t)
    if merged:
        experts.merge()
    idx = torch.full((3, 1), 2)
    seen = []
    hook = experts.lora_layers[0].register_forward_pre_hook(lambda m, a: seen.append(m.single_expert))
    single = experts.forward_routed(x, o, t, idx)
    hook.remove()
    assert seen == [2] and experts.lora_layers[0].single_expert is None  # reset after the pass
    assert torch.allclose(single[:, 0], full[:, 2], atol=1e-5)


def test_only_lora_weights_are_trainable():
    experts = LoRAExperts(trunk(), n_experts=2, rank=2)
    trainable = {n for n, p in experts.named_parameters() if p.requires_grad}
    assert trainable and all(n.endswith(("lora_a", "lora_b")) for n in trainable)
    x, o, t = inputs()
    experts(x, o, t).sum().backward()
    assert all(p.grad is None for n, p in experts.named_parameters() if n not in trainable)


def test_bad_settings_fail_at_construction():
    with pytest.raises(ValueError, match="n_experts"):
        LoRAExperts(trunk(), n_experts=0)
    with pytest.raises(ValueError, match="LoRA rank must be in"):
        LoRAExperts(trunk(), n_experts=2, rank=33)
    with pytest.raises(ValueError, match="expert_index must be in"):
        LoRAExperts(trunk(), n_experts=2).forward_routed(*inputs(2), torch.tensor([[0], [2]]))
