import torch

from corde_rl.concepts.autocgp import AutoCGPEncoder, AutoCGPLoss


def two_phase_data(n=512):
    """Two behaviours told apart by the state: below y = 0 move right, above it move up."""
    y = torch.rand(n) * 2 - 1
    x = torch.rand(n) * 2 - 1
    obs = torch.stack([x, y], -1)[:, None].repeat(1, 2, 1)
    right = torch.tensor([1.0, 0.0]).expand(n, 4, 2)
    up = torch.tensor([0.0, 1.0]).expand(n, 4, 2)
    action = torch.where((y < 0)[:, None, None], right, up)
    goal = obs[:, -1] + action.sum(1) * 0.1
    return obs, action, goal, (y >= 0).long()


def trained(obs, action, goal, *, blind_tail=0, steps=300):
    """An AutoCGP encoder trained on the data (eval mode) and its loss module."""
    enc = AutoCGPEncoder(obs_dim=obs.shape[-1], n_obs_steps=2, n_concepts=4, d_model=32, n_layers=1, n_heads=2,
                         blind_tail=blind_tail)
    enc.set_normalizer(obs)
    loss = AutoCGPLoss(enc, action_dim=2, horizon=4, obs_dim=obs.shape[-1])
    opt = torch.optim.Adam([p for p in loss.parameters() if p.requires_grad], 3e-3)
    for _ in range(steps):
        parts = loss(obs, action, goal)
        opt.zero_grad()
        sum(parts.values()).backward()
        opt.step()
    return enc.eval(), loss


def assert_concepts_split(hard, phase):
    """No concept is shared by the two behaviours (a concept may split one behaviour)."""
    for c in hard.unique():
        share = phase[hard == c].float().mean()
        assert max(share, 1 - share) >= 0.9, f"concept {int(c)} mixes the behaviours ({share:.2f})"


def test_learns_concepts_that_follow_the_behaviour_and_stay_in_use():
    torch.manual_seed(0)
    obs, action, goal, phase = two_phase_data()
    enc, _ = trained(obs, action, goal)
    with torch.no_grad():
        probs = enc(obs)
    assert torch.allclose(probs.sum(-1), torch.ones(len(obs)), atol=1e-5)
    hard = probs.argmax(-1)
    assert_concepts_split(hard, phase)
    assert len(hard.unique()) >= 2
    assert probs.max(-1).values.mean() > 0.6  # confident assignments


def test_frozen_encoder_has_no_trainable_state_in_the_prior():
    from corde_rl.modules.concept_prior import ConceptPriorNet

    enc = AutoCGPEncoder(obs_dim=2, n_obs_steps=2, n_concepts=3, d_model=16, n_layers=1, n_heads=2)
    prior = ConceptPriorNet(enc, n_concepts=3, n_experts=5)
    prior.train()
    assert not enc.training and not any(p.requires_grad for p in enc.parameters())


def test_a_task_blind_encoder_ignores_the_task_id_and_still_follows_the_behaviour():
    """With a one-hot task id that every behaviour shares as its observation's tail, a task-blind encoder's p(c|o)
    is the same whatever the id, and its concepts still split the two behaviours."""
    torch.manual_seed(0)
    obs, action, goal, phase = two_phase_data()
    task = torch.nn.functional.one_hot(torch.randint(2, (len(obs),)), 2).float()
    obs = torch.cat([obs, task[:, None].expand(-1, obs.shape[1], -1)], -1)
    goal = torch.cat([goal, task], -1)
    enc, loss = trained(obs, action, goal, blind_tail=2)
    assert loss.recon_head[-1].out_features == 2  # it reconstructs what it sees, not the id
    flipped = obs.clone()
    flipped[..., 2:] = 1 - flipped[..., 2:]
    with torch.no_grad():
        probs = enc(obs)
        assert torch.equal(probs, enc(flipped))
    assert_concepts_split(probs.argmax(-1), phase)


def test_task_blind_concepts_need_a_task_id_in_the_observation():
    from types import SimpleNamespace

    import pytest

    from corde_rl.builders import Builder
    from corde_rl.tasks.avoiding.task import Avoiding
    from corde_rl.tasks.libero import LiberoTask

    with pytest.raises(ValueError, match="task 'avoiding' has no task id"):
        Builder.task_id_tail(SimpleNamespace(task=Avoiding()))
    suites = LiberoTask.__subclasses__()
    assert len(suites) == 4 and all(Builder.task_id_tail(SimpleNamespace(task=cls())) == 10 for cls in suites)
