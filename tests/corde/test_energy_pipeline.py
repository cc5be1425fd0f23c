"""The distributional (energy) distillation's E-step: its inputs are the one-call planner's, its evidence picks the
expert whose plans match the teacher's, its bank holds what it claims and is kept across a resume."""
import pytest
import torch
from tensordict import TensorDict

from corde_rl.diffusion.plans import replanned_from
from corde_rl.modules.energy_steps import EnergyEvidence
from corde_rl.modules.pipeline import make_corde_energy_pipeline
from corde_rl.objectives.corde_energy import CoRDEEnergyLoss
from corde_rl.policies.one_call import OneCallPlanner
from corde_rl.training.teacher_plans import BankBatches, teacher_plan_bank
from tests.corde.test_pipeline import K, build, policy_of


def energy_policy():
    teacher, prior, experts, router, _ = build()
    return policy_of(teacher, prior, experts, router)


def bank_rows(teacher, b=5, fresh=False):
    warm = teacher.action_normalizer.normalize(torch.randn(b, 8, 2)).clamp(-1, 1)
    return TensorDict({"observation": torch.randn(b, 2, 4), "start_plan": torch.zeros_like(warm) if fresh else warm,
                       "fresh_row": torch.full((b,), fresh), "teacher_plans": torch.randn(b, 3, 8, 2)}, [b])


@pytest.mark.parametrize("fresh", [False, True])
def test_each_experts_training_plans_are_the_one_call_planners_plans_for_the_same_noise(fresh):
    policy = energy_policy()
    teacher = policy.teacher
    pipe = make_corde_energy_pipeline(policy, samples=3, warm_start=0.25, fresh_start=0.8)
    rows = bank_rows(teacher, fresh=fresh)
    with torch.no_grad():
        td = pipe(rows.clone())
    step = int(td["student_timestep"][0])
    assert (td["student_timestep"] == teacher.start_step(0.8 if fresh else 0.25)).all()
    ab = teacher.schedule.alpha_bar(torch.tensor(step))
    noise = (td["student_noisy"] - ab.sqrt() * rows["start_plan"].unsqueeze(1)) / (1 - ab).sqrt()
    planner = OneCallPlanner(policy, warm_start=0.25, fresh_start=0.8, fused=False)
    obs = rows["observation"]
    index = planner.expert(obs, teacher.obs_normalizer.normalize(obs))
    warm_chunk = None if fresh else teacher.action_normalizer.unnormalize(rows["start_plan"])
    for i in range(3):
        plan = teacher.action_normalizer.normalize(planner.plan(obs, warm_chunk, noise[:, i]))
        trained = td["expert_plans"][torch.arange(5), index, i].clamp(-1, 1)
        assert torch.allclose(plan, trained, atol=1e-4)
    assert td["expert_plans"].shape == (5, K, 3, 8, 2) and td["expert_energy"].shape == (5, K)
    assert (td["expert_plans"][:, 0] - td["expert_plans"][:, 1]).abs().max() > 1e-4  # the experts differ


def test_evidence_picks_the_expert_whose_plans_are_distributed_as_the_teachers():
    gen = torch.Generator().manual_seed(0)
    b, m, n = 200, 6, 8
    teacher_plans = 0.5 * torch.randn(b, n, 4, 2, generator=gen)
    match = 0.5 * torch.randn(b, 1, m, 4, 2, generator=gen)
    collapsed = torch.zeros(b, 1, m, 4, 2)  # the teacher's mean: a squared error's best, not the energy score's
    shifted = 0.5 * torch.randn(b, 1, m, 4, 2, generator=gen) + 0.6
    experts = torch.cat([collapsed, match, shifted], 1)
    for measure in ("score", "distance"):
        log_r, score = EnergyEvidence(temperature=0.1, relative=True, measure=measure).module(
            teacher_plans, experts, torch.full((b, 3), 1 / 3))
        assert (log_r.argmax(-1) == 1).float().mean() > 0.8, measure
        assert score.mean(0).argmin() == 1 and not log_r.requires_grad
    with pytest.raises(ValueError, match="measure"):
        EnergyEvidence(measure="mean")


def test_energy_loss_weights_each_experts_score_by_its_responsibility():
    q = torch.tensor([[0.7, 0.2, 0.1], [0.0, 0.0, 1.0]])
    score = torch.rand(2, 3, requires_grad=True)
    logits = torch.zeros(2, 3, requires_grad=True)
    losses = CoRDEEnergyLoss()(TensorDict({"responsibility": q, "expert_energy": score, "router_logits": logits}, [2]))
    assert torch.allclose(losses["loss_expert"], (q * score).sum(-1).mean())
    losses["loss_expert"].backward()
    assert torch.allclose(score.grad, q / 2) and logits.grad is None  # the expert term never reaches the router
    with pytest.raises(ValueError, match="expert_energy"):
        CoRDEEnergyLoss()(TensorDict({"responsibility": q, "expert_energy": score[:, :2], "router_logits": logits}, [2]))


class WindowBuffer:
    def __init__(self, n=8):
        self.gen, self.n = torch.Generator().manual_seed(3), n

    def sample(self):
        return TensorDict({"observation": torch.randn(self.n, 2, 4, generator=self.gen),
                           "action": torch.randn(self.n, 8, 2, generator=self.gen)}, [self.n])


def test_the_bank_holds_replan_starts_fresh_zeros_and_the_teachers_plans_reproducibly():
    teacher, *_ = build()
    scheme = {"nfe": 16, "sampler": "ancestral", "warm_start": 0.3, "fresh_start": None}
    make = lambda: teacher_plan_bank(teacher, WindowBuffer(), rows=20, samples=3, fresh_fraction=0.3,  # noqa: E731
                                     replan_shift=4, replan_lead=None, scheme=scheme, seed=7, progress=False)
    bank = make()
    assert bank.shape == (20,) and bank["teacher_plans"].shape == (20, 3, 8, 2)
    fresh = bank["fresh_row"]
    assert 0 < fresh.sum() < 20 and (bank["start_plan"][fresh] == 0).all()
    source = WindowBuffer()
    windows = torch.cat([source.sample() for _ in range(3)])[:20]
    expected = replanned_from(teacher.action_normalizer.normalize(windows["action"]), 4, 4).clamp(-1, 1)
    assert torch.allclose(bank["start_plan"][~fresh], expected[~fresh])
    assert torch.equal(bank["observation"], windows["observation"])
    assert (bank["teacher_plans"][:, 0] - bank["teacher_plans"][:, 1]).abs().max() > 1e-3  # independent draws
    assert torch.equal(make()["teacher_plans"], bank["teacher_plans"])  # its seed fixes it
    with pytest.raises(ValueError, match="warm_start"):
        teacher_plan_bank(teacher, WindowBuffer(), rows=4, samples=2, fresh_fraction=0.5, replan_shift=4,
                          replan_lead=None, scheme=scheme | {"warm_start": None}, seed=0, progress=False)


def test_bank_batches_draw_every_row_uniformly_and_name_bad_sizes():
    bank = TensorDict({"start_plan": torch.arange(10.0).reshape(10, 1, 1).expand(10, 8, 2)}, [10])
    torch.manual_seed(0)
    drawn = torch.cat([BankBatches(bank, 16).sample()["start_plan"][:, 0, 0] for _ in range(200)])
    counts = torch.bincount(drawn.long(), minlength=10)
    assert counts.sum() == 3200 and counts.min() > 250 and counts.max() < 390  # 320 each, +- 4 std
    with pytest.raises(ValueError, match="batch_size"):
        BankBatches(bank, 0)
