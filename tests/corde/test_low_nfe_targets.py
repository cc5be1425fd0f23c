import pytest
import torch

from corde_rl.diffusion import ode_endpoint
from corde_rl.modules.concept_prior import ConceptPriorNet
from corde_rl.modules.diffusion_steps import NoisingStep, TeacherEps
from tests.corde.test_pipeline import ToyEncoder, batch, build


def test_fresh_rows_hold_pure_noise_at_the_fresh_step_and_the_rest_stay_in_range():
    teacher, *_ = build()
    step = NoisingStep(teacher, t_range=(0, 9), fresh_step=12, fresh_fraction=0.5)
    td = step(batch(400).set("action_norm", torch.full((400, 8, 2), 0.7)))
    fresh = td["timestep"] == 12
    assert 120 < fresh.sum() < 280 and (td["timestep"][~fresh] < 9).all()
    ab = teacher.schedule.alpha_bar(torch.tensor(12))
    assert torch.allclose(td["noisy_action"][fresh], (1 - ab).sqrt() * td["noise"][fresh])  # no data in it
    assert not torch.allclose(td["noisy_action"][~fresh], td["noise"][~fresh])
    with pytest.raises(ValueError, match="fresh_step"):
        NoisingStep(teacher, fresh_fraction=0.5)
    with pytest.raises(ValueError, match="fresh_fraction"):
        NoisingStep(teacher, fresh_step=3, fresh_fraction=1.5)


def test_one_target_step_is_the_teachers_eps_and_more_steps_jump_to_its_ddim_endpoint():
    teacher, *_ = build()
    td = batch(5).set("noisy_action", torch.randn(5, 8, 2)).set("obs_norm", torch.randn(5, 2, 4))
    td.set("timestep", torch.tensor([15, 10, 6, 3, 0]))
    plain = TeacherEps(teacher, 1)(td.clone())["teacher_eps"]
    assert torch.allclose(plain, teacher(td["noisy_action"], td["obs_norm"], td["timestep"]))
    jump = TeacherEps(teacher, 6)(td.clone())["teacher_eps"]
    x0, _ = teacher.schedule.split_prediction(jump, td["noisy_action"], td["timestep"], "epsilon")
    end = ode_endpoint(lambda x, t: teacher(x, td["obs_norm"], t), teacher.schedule, x_t=td["noisy_action"],
                       t=td["timestep"], n_steps=6)
    assert torch.allclose(x0, end, atol=1e-4)
    assert (jump - plain).abs().max() > 1e-3  # the multi-step target is not the one-step one


def test_assignment_mapping_gives_each_concept_one_leaning_expert():
    prior = ConceptPriorNet(ToyEncoder(), n_concepts=3, n_experts=4, mapping_init="assignment",
                            generator=torch.Generator().manual_seed(0), init_peak=0.7)
    mapping = prior.mapping
    assert torch.allclose(mapping.sum(-1), torch.ones(3))
    assert torch.allclose(mapping.max(-1).values, torch.full((3,), 0.7))
    assert len(set(mapping.argmax(-1).tolist())) == 3  # C <= K: distinct experts
    with pytest.raises(ValueError, match="init_peak"):
        ConceptPriorNet(ToyEncoder(), n_concepts=3, n_experts=4, mapping_init="assignment", init_peak=0.1)


def test_pure_noise_target_is_the_teachers_whole_chain_from_the_same_noise():
    teacher, *_ = build()
    last = teacher.schedule.num_steps - 1
    step = NoisingStep(teacher, t_range=(0, 9), fresh_step=12, fresh_fraction=0.5, chain_start=True)
    td = step(batch(64).set("action_norm", torch.full((64, 8, 2), 0.7)))
    td.set("obs_norm", torch.randn(64, 2, 4))
    fresh = td["timestep"] == 12
    assert fresh.any() and (~fresh).any()
    assert (td["chain_timestep"][fresh] == last).all()
    assert torch.equal(td["chain_timestep"][~fresh], td["timestep"][~fresh])
    assert torch.equal(td["chain_start"][~fresh], td["noisy_action"][~fresh])
    eps = TeacherEps(teacher, 6, chain_start=True)(td.clone())["teacher_eps"]
    x0, _ = teacher.schedule.split_prediction(eps, td["noisy_action"], td["timestep"], "epsilon")
    ab_last = teacher.schedule.alpha_bar(torch.tensor(last))
    from_noise = ode_endpoint(lambda x, t: teacher(x, td["obs_norm"], t), teacher.schedule,
                              x_t=(1 - ab_last).sqrt() * td["noise"], t=torch.full((64,), last), n_steps=6)
    from_own = ode_endpoint(lambda x, t: teacher(x, td["obs_norm"], t), teacher.schedule,
                            x_t=td["noisy_action"], t=td["timestep"], n_steps=6)
    assert torch.allclose(x0[fresh], from_noise[fresh], atol=1e-4)  # fresh rows: the whole chain
    assert torch.allclose(x0[~fresh], from_own[~fresh], atol=1e-4)  # the rest: the chain from their own x_t
    assert (x0[fresh] - from_own[fresh]).abs().max() > 1e-3
    with pytest.raises(ValueError, match="target_steps"):
        TeacherEps(teacher, 1, chain_start=True)


@pytest.mark.parametrize("lead", [None, 0, (0, 3)])
def test_replan_rows_hold_a_plans_padded_rest_noised_to_the_warm_step_and_chain_from_it(lead):
    """A replan row is what ChunkedActor hands a warm replan: a plan's rest after ``replan_shift`` actions,
    padded with its last action, noised to the warm step. The rest runs ``replan_lead`` steps ahead of the row's
    observation: by default ``replan_shift`` (the row's chunk shifted, shift_plan), 0 the inference shape (the
    plan made ``replan_shift`` steps earlier, shifted: the chunk's head padded), a pair drawn per row. Fresh rows
    and the rest are as before."""
    from corde_rl.diffusion.plans import replanned_from

    teacher, *_ = build()
    step = NoisingStep(teacher, t_range=(0, 13), fresh_step=12, fresh_fraction=0.3, chain_start=True,
                       replan_step=4, replan_fraction=0.4, replan_shift=3, replan_lead=lead)
    action = torch.arange(8.0).reshape(1, 8, 1).expand(600, 8, 2) / 8 + torch.randn(600, 1, 2)
    td = step(batch(600).set("action_norm", action.clone()))
    t, noise = td["timestep"], td["noise"]
    ab = teacher.schedule.alpha_bar(torch.tensor(4))
    leads = {None: [3], 0: [0], (0, 3): [0, 1, 2, 3]}[lead]
    warm_at = {k: ab.sqrt() * replanned_from(action, 3, k).clamp(-1, 1) + (1 - ab).sqrt() * noise
               for k in range(4)}  # clamped as the sampler does
    match = {k: torch.isclose(td["noisy_action"], w, atol=1e-6).flatten(1).all(-1) for k, w in warm_at.items()}
    is_warm = torch.stack([match[k] for k in leads]).any(0)
    fresh = torch.isclose(td["noisy_action"], (1 - teacher.schedule.alpha_bar(torch.tensor(12))).sqrt() * noise,
                          atol=1e-6).flatten(1).all(-1)
    assert 170 < is_warm.sum() < 310 and 110 < fresh.sum() < 250 and not (is_warm & fresh).any()
    assert (t[is_warm] == 4).all() and (t[fresh] == 12).all()
    clamped = {k: replanned_from(action, 3, k).clamp(-1, 1) for k in range(4)}
    for k in set(range(4)) - set(leads):  # no row holds a lead outside the setting, where the leads tell apart
        apart = torch.stack([(clamped[k] != clamped[j]).flatten(1).any(-1) for j in leads]).all(0)
        assert (is_warm & apart).sum() > 100 and not (match[k] & apart).any()
    if len(leads) > 1:
        assert all((match[k] & is_warm).sum() > 20 for k in leads)  # every lead drawn
    rest = ~is_warm & ~fresh
    plain = teacher.schedule.add_noise(action, noise, t)
    assert torch.allclose(td["noisy_action"][rest], plain[rest], atol=1e-6)  # the true chunk, at its own t
    assert torch.equal(td["chain_start"][is_warm], td["noisy_action"][is_warm])  # the chain from the warm input
    assert torch.equal(td["chain_timestep"][is_warm], t[is_warm])
    assert (action.abs() > 1).any()
    with pytest.raises(ValueError, match="replan_fraction"):
        NoisingStep(teacher, fresh_step=12, fresh_fraction=0.7, replan_step=4, replan_fraction=0.4, replan_shift=3)
    with pytest.raises(ValueError, match="replan_shift"):
        NoisingStep(teacher, replan_step=4, replan_fraction=0.4, replan_shift=8)
    with pytest.raises(ValueError, match="replan_lead"):
        NoisingStep(teacher, replan_step=4, replan_fraction=0.4, replan_shift=3, replan_lead=4)


def test_no_replan_rows_leaves_the_batches_as_they_were():
    teacher, *_ = build()
    kwargs = dict(t_range=(0, 9), fresh_step=12, fresh_fraction=0.5, chain_start=True)
    action = torch.randn(64, 8, 2)
    outs = []
    for extra in ({}, dict(replan_step=4, replan_fraction=0.0, replan_shift=3)):
        torch.manual_seed(0)
        outs.append(NoisingStep(teacher, **kwargs, **extra)(batch(64).set("action_norm", action.clone())))
    for key in ("timestep", "noise", "noisy_action", "chain_timestep", "chain_start"):
        assert torch.equal(outs[0][key], outs[1][key])


def test_rows_marked_replan_row_are_replans_whatever_the_fractions():
    from corde_rl.diffusion import shift_plan

    teacher, *_ = build()
    step = NoisingStep(teacher, t_range=(0, 13), fresh_step=12, fresh_fraction=0.5, chain_start=True,
                       replan_step=4, replan_fraction=0.0, replan_shift=3)
    action = torch.rand(200, 8, 2) * 2 - 1
    marked = torch.arange(200) % 4 == 0
    td = step(batch(200).set("action_norm", action.clone()).set("replan_row", marked))
    ab = teacher.schedule.alpha_bar(torch.tensor(4))
    warm = ab.sqrt() * shift_plan(action, 3) + (1 - ab).sqrt() * td["noise"]
    assert (td["timestep"][marked] == 4).all()
    torch.testing.assert_close(td["noisy_action"][marked], warm[marked])
    assert torch.equal(td["chain_start"][marked], td["noisy_action"][marked])
    rest = td["timestep"][~marked]
    assert ((rest == 12).float().mean() - 0.5).abs() < 0.15 and (rest != 4).sum() > 100  # the others as before
    unmarked = NoisingStep(teacher, t_range=(0, 13), fresh_step=12, fresh_fraction=0.5)
    with pytest.raises(ValueError, match="replan_step"):
        unmarked(batch(200).set("action_norm", action.clone()).set("replan_row", marked))


def test_a_replan_rows_warm_plan_is_the_earlier_plan_shifted_as_the_actor_shifts_it():
    """Along one demonstration, the chunk from step s - k, shifted by k as ChunkedActor shifts a plan after k
    executed actions, is the warm plan ``replanned_from`` builds from the chunk at step s with lead 0; with lead
    k it is the chunk at s shifted; per-row leads pick per row."""
    from corde_rl.diffusion import shift_plan
    from corde_rl.diffusion.plans import replanned_from

    actions, horizon = torch.randn(40, 3), 8
    chunk = lambda s: actions[s:s + horizon].unsqueeze(0)  # noqa: E731
    for k in (1, 3, 4, 7):
        for s in range(k, 40 - horizon):
            assert torch.equal(replanned_from(chunk(s), k), shift_plan(chunk(s - k), k))
        assert not torch.equal(replanned_from(chunk(10), k), shift_plan(chunk(10), k))
        assert torch.equal(replanned_from(chunk(10), k, k), shift_plan(chunk(10), k))
    both = torch.cat([chunk(12), chunk(20)])
    mixed = replanned_from(both, 4, torch.tensor([0, 4]))
    assert torch.equal(mixed[:1], shift_plan(chunk(8), 4)) and torch.equal(mixed[1:], shift_plan(chunk(20), 4))
    with pytest.raises(ValueError, match="lead"):
        replanned_from(both, 4, 5)
