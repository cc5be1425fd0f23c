"""The energy score: its value, that it is proper (the target itself scores best) and that minimising it keeps a
distribution's spread where a squared error collapses it to the mean."""
import pytest
import torch

from corde_rl.corde import energy_distance, energy_score


def test_two_samples_one_target_by_hand():
    samples = torch.tensor([[[0.0], [3.0]]])  # [1, m=2, D=1]
    target = torch.tensor([[[1.0]]])
    # (|0 - 1| + |3 - 1|) / 2 - |0 - 3| / 2
    assert energy_score(samples, target).item() == pytest.approx(1.5 - 1.5)
    far = torch.tensor([[[5.0]]])
    assert energy_score(samples, far).item() == pytest.approx((5 + 2) / 2 - 1.5)


def test_nonnegative_and_finite_gradient_with_coinciding_samples():
    gen = torch.Generator().manual_seed(0)
    samples = torch.randn(64, 5, 3, generator=gen)
    samples[:, 1] = samples[:, 0]  # two samples at one point, and a target there too
    targets = torch.cat([samples[:, :1], torch.randn(64, 3, 3, generator=gen)], 1)
    samples.requires_grad_(True)
    score = energy_score(samples, targets)
    assert (score >= -1e-6).all()
    score.sum().backward()
    assert torch.isfinite(samples.grad).all()


def test_proper_the_target_distribution_scores_lowest():
    gen = torch.Generator().manual_seed(1)
    rows, m, n = 4000, 8, 8
    targets = torch.randn(rows, n, 2, generator=gen)  # N(0, I)
    noise = torch.randn(rows, m, 2, generator=gen)
    scores = {scale: energy_score(scale * noise, targets).mean().item() for scale in (0.0, 0.5, 1.0, 2.0)}
    assert min(scores, key=scores.get) == 1.0
    assert scores[0.0] - scores[1.0] > 0.05 and scores[2.0] - scores[1.0] > 0.05  # far beyond the MC error here


def test_minimising_it_learns_the_spread_a_squared_error_collapses():
    """A one-call generator x = mu + s z against draws of N(2, 0.5^2): the energy score recovers (2, 0.5); the mean
    squared error to the same draws recovers the mean with s -> 0 (a blurred, collapsed plan)."""
    fits = {}
    for name in ("energy", "squared"):
        torch.manual_seed(0)
        mu, log_s = torch.zeros(1, requires_grad=True), torch.zeros(1, requires_grad=True)
        opt = torch.optim.Adam([mu, log_s], lr=0.05)
        for _ in range(600):
            targets = 2.0 + 0.5 * torch.randn(256, 8, 1)
            samples = mu + log_s.exp() * torch.randn(256, 4, 1)
            if name == "energy":
                loss = energy_score(samples, targets).mean()
            else:
                loss = (samples.unsqueeze(2) - targets.unsqueeze(1)).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        fits[name] = (mu.item(), log_s.exp().item())
    assert fits["energy"][0] == pytest.approx(2.0, abs=0.05) and fits["energy"][1] == pytest.approx(0.5, abs=0.05)
    assert fits["squared"][0] == pytest.approx(2.0, abs=0.05) and fits["squared"][1] < 0.1


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match="at least 2 samples"):
        energy_score(torch.zeros(3, 1, 2), torch.zeros(3, 4, 2))
    with pytest.raises(ValueError, match="differ in size"):
        energy_score(torch.zeros(3, 2, 2), torch.zeros(3, 4, 5))


def test_the_energy_distance_is_twice_the_score_less_the_targets_spread_and_zero_at_a_match():
    samples, targets = torch.tensor([[[0.0], [3.0]]]), torch.tensor([[[1.0], [2.0]]])
    # 2 * ((1 + 2 + 2 + 1) / 4 - 3 / 2) - |1 - 2|: an unbiased estimate, below 0 here
    assert energy_distance(samples, targets).item() == pytest.approx(-1.0)
    gen = torch.Generator().manual_seed(2)
    targets = torch.randn(4000, 8, 2, generator=gen)
    same = energy_distance(torch.randn(4000, 8, 2, generator=gen), targets).mean().item()
    shifted = energy_distance(torch.randn(4000, 8, 2, generator=gen) + 0.5, targets).mean().item()
    assert abs(same) < 0.02 and shifted > 0.15
    with pytest.raises(ValueError, match="at least 2 target draws"):
        energy_distance(torch.zeros(3, 2, 2), torch.zeros(3, 1, 2))
