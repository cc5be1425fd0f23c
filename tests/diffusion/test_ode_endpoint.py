import pytest
import torch

from corde_rl.diffusion import NoiseSchedule, consistent_eps, ode_endpoint, sample
from corde_rl.diffusion.samplers import ddim_step
from tests.diffusion.test_samplers import exact_eps_for_gaussian


def test_endpoint_is_the_probability_flow_map_from_each_rows_own_step():
    # Gaussian data: the flow from (x_t, t) ends at mu + std * (x_t - sqrt(ab) mu) / sqrt(ab std^2 + 1 - ab)
    schedule = NoiseSchedule(1000)  # fine steps: the discretisation error is small
    mu, std = torch.tensor(0.2), torch.tensor(0.4)
    t = torch.tensor([999, 800, 500, 150, 40])
    x_t = torch.randn(5, 1, generator=torch.Generator().manual_seed(0))
    ab = schedule.alpha_bar(t)[:, None]
    exact = mu + std * (x_t - ab.sqrt() * mu) / (ab * std ** 2 + 1 - ab).sqrt()
    out = ode_endpoint(exact_eps_for_gaussian(schedule, mu, std), schedule, x_t=x_t, t=t, n_steps=1000, clip=None)
    assert torch.allclose(out, exact, atol=0.01)


def test_rows_batched_together_equal_rows_run_alone_and_match_the_ddim_sampler():
    schedule = NoiseSchedule(64)
    model = exact_eps_for_gaussian(schedule, torch.tensor(-0.1), torch.tensor(0.6))
    t = torch.tensor([40, 7, 2])
    x_t = torch.randn(3, 4, 2, generator=torch.Generator().manual_seed(1))
    together = ode_endpoint(model, schedule, x_t=x_t, t=t, n_steps=5)
    for b in range(3):
        alone = ode_endpoint(model, schedule, x_t=x_t[b:b + 1], t=t[b:b + 1], n_steps=5)
        assert torch.allclose(together[b:b + 1], alone, atol=1e-6)
    # row 0 visits the DDIM sampler's own timesteps from step 40: same chain, same end
    gen = torch.Generator().manual_seed(5)
    noise = torch.randn(x_t[:1].shape, generator=torch.Generator().manual_seed(5))
    x_init = (x_t[:1] - (1 - schedule.alpha_bar(t[:1])).sqrt() * noise) / schedule.alpha_bar(t[:1]).sqrt()
    via_sampler = sample(model, schedule, shape=(1, 4, 2), nfe=5, sampler="ddim", clip=None, x_init=x_init,
                         t_start=40, generator=gen)
    assert torch.allclose(ode_endpoint(model, schedule, x_t=x_t[:1], t=t[:1], n_steps=5, clip=None), via_sampler,
                          atol=1e-5)


def test_consistent_eps_jumps_exactly_to_the_endpoint():
    schedule = NoiseSchedule(64)
    x_t, x0 = torch.randn(6, 3), torch.rand(6, 3) * 2 - 1
    for step in (0, 20, 50):
        t = torch.full((6,), step)
        eps = consistent_eps(schedule, x_t, t, x0)
        assert torch.allclose(ddim_step(schedule, x0, eps=eps, t_now=step, t_prev=-1, eta=0.0), x0)
        x0_back, _ = schedule.split_prediction(eps, x_t, t, "epsilon")
        assert torch.allclose(x0_back, x0, atol=1e-4)


def test_one_step_endpoint_is_the_clipped_one_step_estimate():
    schedule = NoiseSchedule(64)
    model = exact_eps_for_gaussian(schedule, torch.tensor(0.0), torch.tensor(1.0))
    x_t, t = torch.randn(8, 2) * 3, torch.full((8,), 30)
    x0, _ = schedule.split_prediction(model(x_t, t), x_t, t, "epsilon")
    assert torch.allclose(ode_endpoint(model, schedule, x_t=x_t, t=t, n_steps=1), x0.clamp(-1, 1))
    with pytest.raises(ValueError, match="n_steps"):
        ode_endpoint(model, schedule, x_t=x_t, t=t, n_steps=0)
