"""On-policy replan rows: what the rollouts record, how batches take them, and their resume state."""
import pytest
import torch

from corde_rl.diffusion import shift_plan
from corde_rl.tasks import get_task
from corde_rl.training.on_policy import OnPolicyReplans, collect_replans
from tests.corde.test_pipeline import batch, build, policy_of

SCHEME = dict(nfe=1, sampler="ddim", warm_start=0.2, fresh_start=0.8, n_action_steps=4)


def toy_policy():
    torch.manual_seed(0)
    return policy_of(*build()[:4]).eval()  # Avoiding's sizes: 4 observations, 2 actions


def test_rows_are_the_warm_replans_inputs_the_actor_passed():
    policy, task = toy_policy(), get_task("avoiding")
    warm_inputs = []
    original = type(policy).make_planner

    def recording_planner(self, **kw):
        planner = original(self, **kw)
        plan = planner.plan
        planner.plan = lambda obs, warm=None, noise=None: (warm_inputs.append(warm) if warm is not None else None,
                                                          plan(obs, warm, noise))[1]
        return planner

    type(policy).make_planner = recording_planner
    try:
        rows = collect_replans(policy, task, n_episodes=6, seed=0, **SCHEME)
    finally:
        type(policy).make_planner = original
    warm = torch.cat(warm_inputs)
    assert len(rows) == len(warm) > 6 and rows["replan_row"].all()
    assert rows["observation"].shape[1:] == (2, 4) and rows["action"].shape[1:] == (8, 2)
    torch.testing.assert_close(shift_plan(rows["action"], 4), warm)
    with pytest.raises(ValueError, match="warm_start"):
        collect_replans(policy, task, n_episodes=2, seed=0, **(SCHEME | {"warm_start": None}))


class DemoBatches:
    def sample(self):
        return batch(16)


def test_batches_take_the_rows_after_the_first_collection_and_resume_alike():
    policy, task = toy_policy(), get_task("avoiding")
    source = OnPolicyReplans(policy, task, buffer=DemoBatches(), fraction=0.25, start=3, every=2, episodes=4,
                             sampling=SCHEME)
    assert not source.sample()["replan_row"].any()
    torch.manual_seed(5)
    source(None, 0)
    assert source.rows is None  # not due yet
    source(None, 2)  # after the third update
    after = torch.rand(3)
    torch.manual_seed(5)
    assert torch.equal(torch.rand(3), after)  # the training's random stream is untouched by the rollouts
    first = len(source.rows)
    out = source.sample()
    assert out["replan_row"].sum() == 4 and out["replan_row"][-4:].all() and len(out) == 16
    stored = {tuple(a.flatten().tolist()) for a in source.rows["action"]}
    assert all(tuple(a.flatten().tolist()) in stored for a in out["action"][-4:])
    source(None, 4)
    assert len(source.rows) > first and source.collections == 2  # aggregated
    resumed = OnPolicyReplans(policy, task, buffer=DemoBatches(), fraction=0.25, start=3, every=2, episodes=4,
                              sampling=SCHEME)
    resumed.load_state_dict(source.state_dict())
    torch.manual_seed(1)
    a = source.sample()
    torch.manual_seed(1)
    b = resumed.sample()
    assert torch.equal(a["action"], b["action"]) and torch.equal(a["observation"], b["observation"])


def test_energy_rows_are_the_students_replans_with_the_teachers_plans_from_them():
    from corde_rl.training.teacher_plans import BANK_KEYS, BankBatches, replan_rows, teacher_plan_bank, \
        with_teacher_plans
    from tests.corde.test_energy_pipeline import WindowBuffer

    policy, task = toy_policy(), get_task("avoiding")
    teacher = policy.teacher
    scheme = {"nfe": 16, "sampler": "ancestral", "warm_start": 0.3, "fresh_start": None}
    bank = teacher_plan_bank(teacher, WindowBuffer(), rows=32, samples=2, fresh_fraction=0.25, replan_shift=4,
                             replan_lead=None, scheme=scheme, seed=0, progress=False)
    seen = []

    def convert(rows, collection):
        seen.append(rows)
        return with_teacher_plans(teacher, replan_rows(teacher, rows, shift=4), samples=2, scheme=scheme, seed=collection,
                                  progress=False)

    source = OnPolicyReplans(policy, task, buffer=BankBatches(bank, 16), fraction=0.25, start=1, every=5, episodes=4,
                             sampling=SCHEME, convert=convert, row_keys=BANK_KEYS)
    assert set(source.sample().keys()) == set(BANK_KEYS)
    source(None, 0)
    own = source.rows
    expected = teacher.action_normalizer.normalize(shift_plan(seen[0]["action"], 4)).clamp(-1, 1)
    assert torch.equal(own["start_plan"], expected) and not own["fresh_row"].any()
    assert own["teacher_plans"].shape[1:] == (2, 8, 2) and torch.isfinite(own["teacher_plans"]).all()
    out = source.sample()
    starts = {tuple(a.flatten().tolist()) for a in own["start_plan"]}
    assert all(tuple(a.flatten().tolist()) in starts for a in out["start_plan"][-4:])
    resumed = OnPolicyReplans(policy, task, buffer=BankBatches(bank, 16), fraction=0.25, start=1, every=5, episodes=4,
                              sampling=SCHEME, convert=convert, row_keys=BANK_KEYS)
    resumed.load_state_dict(source.state_dict())
    assert torch.equal(resumed.rows["teacher_plans"], own["teacher_plans"])
