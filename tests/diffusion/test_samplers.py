import pytest
import torch

from corde_rl.diffusion import NoiseSchedule, sample, sampling_timesteps

NFES = [1, 2, 8, 32, 64]


def exact_eps_for_gaussian(schedule, mu, std):
    """The exact noise prediction E[eps | x_t] for data x0 ~ N(mu, std^2) (elementwise)."""
    def model(x, t):
        ab = schedule.alpha_bar(t).reshape(-1, *([1] * (x.dim() - 1)))
        var = ab * std ** 2 + (1 - ab)
        return (1 - ab).sqrt() * (x - ab.sqrt() * mu) / var
    return model


@pytest.mark.parametrize("nfe", NFES)
@pytest.mark.parametrize("sampler", ["ancestral", "ddim"])
def test_point_mass_recovered_exactly_at_every_nfe(nfe, sampler):
    schedule = NoiseSchedule(64)
    target = torch.tensor([0.3, -0.7])
    out = sample(exact_eps_for_gaussian(schedule, target, 0.0), schedule, shape=(5, 2), nfe=nfe, sampler=sampler)
    assert torch.allclose(out, target.expand(5, 2), atol=1e-3)


@pytest.mark.parametrize("sampler", ["ancestral", "ddim"])
def test_gaussian_moments_match_with_many_steps(sampler):
    # the discretisation error shrinks with the number of steps (64 steps: std 0.28 ancestral)
    schedule = NoiseSchedule(1000)
    mu, std = torch.tensor(0.2), torch.tensor(0.3)
    out = sample(exact_eps_for_gaussian(schedule, mu, std), schedule, shape=(20000, 1), nfe=1000, sampler=sampler,
                 clip=None, generator=torch.Generator().manual_seed(0))
    assert out.mean().item() == pytest.approx(0.2, abs=0.01)
    assert out.std().item() == pytest.approx(0.3, abs=0.01)


def test_ddim_is_the_probability_flow_map_ancestral_adds_noise():
    # for Gaussian data the probability-flow ODE maps the initial noise z to mu + std * z
    schedule = NoiseSchedule(64)
    mu, std = torch.tensor(0.1), torch.tensor(0.5)
    model = exact_eps_for_gaussian(schedule, mu, std)
    z = torch.randn((6, 1), generator=torch.Generator().manual_seed(1))
    ode = sample(model, schedule, shape=(6, 1), nfe=64, sampler="ddim", clip=None,
                 generator=torch.Generator().manual_seed(1))
    assert torch.allclose(ode, mu + std * z, atol=0.02)
    sde = sample(model, schedule, shape=(6, 1), nfe=64, sampler="ancestral", clip=None,
                 generator=torch.Generator().manual_seed(1))
    assert (sde - (mu + std * z)).abs().max() > 0.05


def test_trailing_timesteps_and_bad_nfe():
    assert sampling_timesteps(64, 1) == [63]
    assert sampling_timesteps(64, 64) == list(range(63, -1, -1))
    steps = sampling_timesteps(64, 8)
    assert steps[0] == 63 and steps == sorted(steps, reverse=True) and len(set(steps)) == 8
    with pytest.raises(ValueError, match="nfe must be in"):
        sampling_timesteps(64, 65)
    with pytest.raises(ValueError, match="unknown sampler"):
        sample(lambda x, t: x, NoiseSchedule(4), shape=(1, 1), nfe=1, sampler="euler")


def test_add_noise_matches_marginal():
    schedule = NoiseSchedule(64)
    t = torch.full((100000,), 40)
    x = schedule.add_noise(torch.ones(100000), torch.randn(100000), t)
    ab = schedule.alpha_bar(torch.tensor(40))
    assert x.mean().item() == pytest.approx(ab.sqrt().item(), abs=0.01)
    assert x.var().item() == pytest.approx((1 - ab).item(), abs=0.01)


def test_warm_start_keeps_low_noise_starts_and_forgets_high_noise_ones():
    schedule = NoiseSchedule(64)
    model = exact_eps_for_gaussian(schedule, torch.tensor(0.0), torch.tensor(1.0))
    x_init = torch.linspace(-0.9, 0.9, 10)[:, None]
    g = lambda: torch.Generator().manual_seed(3)  # noqa: E731
    near = sample(model, schedule, shape=(10, 1), nfe=3, sampler="ddim", x_init=x_init, t_start=2, generator=g())
    noise_std = (1 - schedule.alpha_bar(torch.tensor(2))).sqrt()
    assert (near - x_init).abs().max() < 4 * noise_std < 0.5
    far_a = sample(model, schedule, shape=(10, 1), nfe=8, sampler="ddim", x_init=x_init, t_start=63, generator=g())
    far_b = sample(model, schedule, shape=(10, 1), nfe=8, sampler="ddim", x_init=-x_init, t_start=63, generator=g())
    assert (far_a - far_b).abs().max() < 0.01  # alpha-bar at step 63 is ~2e-7: the start is forgotten
    assert sampling_timesteps(64, 13, start=12) == list(range(12, -1, -1))
    with pytest.raises(ValueError, match="together"):
        sample(model, schedule, shape=(1, 1), nfe=1, sampler="ddim", x_init=x_init[:1])
