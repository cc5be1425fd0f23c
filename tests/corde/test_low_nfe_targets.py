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
