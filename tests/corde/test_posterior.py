import math

import numpy as np
import pytest
import torch
from scipy.optimize import minimize
from tensordict import TensorDict

from corde_rl.corde.posterior import concept_confidence, entropy, fuse_posterior, structural_prior
from corde_rl.objectives.corde import CoRDELoss


def kl(q, p):
    return float(np.sum(q * (np.log(q) - np.log(p))))


def numerical_minimiser(r_bar, p_struct, lam):
    """argmin over the simplex of KL(q||r̄) + λ KL(q||p), by softmax parameterisation."""
    def objective(theta):
        q = np.exp(theta - theta.max())
        q /= q.sum()
        return kl(q, r_bar) + lam * kl(q, p_struct)
    best = minimize(objective, np.zeros(len(r_bar)), method="BFGS", options={"gtol": 1e-12, "maxiter": 5000})
    q = np.exp(best.x - best.x.max())
    return q / q.sum()


def random_simplex(rng, k):
    x = rng.gamma(0.7, size=k)
    return x / x.sum()


@pytest.mark.parametrize("lam", [0.0, 0.3, 1.0, 4.0, 25.0])
def test_closed_form_equals_numerical_minimiser(lam):
    rng = np.random.default_rng(int(lam * 10))
    for _ in range(5):
        r_bar, p_struct = random_simplex(rng, 6), random_simplex(rng, 6)
        log_q = fuse_posterior(torch.tensor(np.log(r_bar))[None], torch.tensor(np.log(p_struct))[None],
                               torch.tensor([lam]))
        np.testing.assert_allclose(log_q.exp()[0].numpy(), numerical_minimiser(r_bar, p_struct, lam), atol=1e-4)


def test_lambda_zero_gives_evidence_and_infinite_gives_prior():
    rng = np.random.default_rng(0)
    r_bar = torch.tensor(np.stack([random_simplex(rng, 5) for _ in range(4)]))
    p_struct = torch.tensor(np.stack([random_simplex(rng, 5) for _ in range(4)]))
    q0 = fuse_posterior(r_bar.log(), p_struct.log(), torch.zeros(4)).exp()
    assert torch.allclose(q0, r_bar, atol=1e-12)
    q_inf = fuse_posterior(r_bar.log(), p_struct.log(), torch.full((4,), math.inf)).exp()
    assert torch.allclose(q_inf, p_struct, atol=1e-12)


def test_theorem1_entropy_tends_to_prior_entropy():
    rng = np.random.default_rng(1)
    r_bar = torch.tensor(random_simplex(rng, 8))[None]
    p_struct = torch.tensor(random_simplex(rng, 8))[None]
    gaps = []
    for lam in [1.0, 10.0, 100.0, 1e3, 1e4, 1e6]:
        q = fuse_posterior(r_bar.log(), p_struct.log(), torch.tensor([lam])).exp()
        gaps.append(abs(entropy(q) - entropy(p_struct)).item())
    assert all(b <= a + 1e-12 for a, b in zip(gaps, gaps[1:]))
    assert gaps[-1] < 1e-4


def test_finite_for_huge_lambda_and_underflowing_evidence():
    log_evidence = torch.log_softmax(torch.tensor([[0.0, -1e4, -1e5, -3e38]]), -1)
    log_prior = torch.log(torch.tensor([[0.1, 0.2, 0.3, 0.4]]))
    for lam in [0.0, 1e-3, 1.0, 1e3, 1e6]:
        q = fuse_posterior(log_evidence, log_prior, torch.tensor([lam])).exp()
        assert torch.isfinite(q).all() and torch.allclose(q.sum(-1), torch.ones(1))
    # a prior with an impossible expert: zero posterior there, still finite
    zero_prior = torch.log(torch.tensor([[0.5, 0.5, 0.0, 0.0]]))
    q = fuse_posterior(torch.log_softmax(torch.zeros(1, 4), -1), zero_prior, torch.tensor([2.0])).exp()
    assert torch.isfinite(q).all() and q[0, 2:].abs().max() == 0


def test_confidence_and_structural_prior():
    probs = torch.tensor([[1.0, 0.0, 0.0], [1 / 3, 1 / 3, 1 / 3], [0.5, 0.5, 0.0]])
    gamma = concept_confidence(probs)
    assert torch.allclose(gamma, torch.tensor([1.0, 0.0, 1 - math.log(2) / math.log(3)]), atol=1e-6)
    mapping = torch.tensor([[0.7, 0.3], [0.2, 0.8], [0.5, 0.5]])
    prior = structural_prior(probs, mapping)
    assert torch.allclose(prior[0], mapping[0]) and torch.allclose(prior.sum(-1), torch.ones(3))
    assert torch.allclose(prior[2], torch.tensor([0.45, 0.55]))


def corde_errors(teacher_eps, expert_eps, q):
    """Per-sample (mixture error, q-weighted expert error) [B], each from CoRDELoss on that sample alone.

    With ``router_target="score"`` and router logits log q, ``loss_router`` is the mixture's score
    error ||eps_T - sum_z q_z eps_z||^2 and ``loss_expert`` is sum_z q_z ||eps_T - eps_z||^2 (both
    averaged over the H x A chunk entries, uniform weighting). Also returns the batch losses.
    """
    loss = CoRDELoss(router_target="score")
    td = TensorDict({"responsibility": q, "expert_eps": expert_eps, "teacher_eps": teacher_eps,
                     "router_logits": q.log()}, batch_size=q.shape[:1])
    per_sample = [loss(td[b:b + 1]) for b in range(q.shape[0])]
    mixture_err = torch.stack([out["loss_router"] for out in per_sample])
    weighted_err = torch.stack([out["loss_expert"] for out in per_sample])
    return mixture_err, weighted_err, loss(td)


def test_theorem2_mixture_error_is_bounded_by_weighted_expert_errors():
    torch.manual_seed(0)
    b, k, h, a = 64, 8, 16, 2
    teacher = torch.randn(b, h, a, dtype=torch.float64)
    experts = teacher[:, None] + torch.randn(b, k, h, a, dtype=torch.float64) * torch.rand(b, k, 1, 1, dtype=torch.float64)
    q = torch.softmax(torch.randn(b, k, dtype=torch.float64) * 3, -1)
    mixture_err, weighted_err, batch = corde_errors(teacher, experts, q)
    assert mixture_err.shape == weighted_err.shape == (b,)
    # Jensen, per sample: ||u_T - sum_z q_z u_z||^2 <= sum_z q_z ||u_T - u_z||^2
    assert (mixture_err <= weighted_err + 1e-12).all()
    # the gap is the q-weighted spread of the experts around their mixture (so it is strict here)
    mean = (q[..., None, None] * experts).sum(1, keepdim=True)
    spread = (q * (experts - mean).pow(2).flatten(2).mean(-1)).sum(-1)
    torch.testing.assert_close(weighted_err - mixture_err, spread)
    assert (spread > 0).all() and spread.mean() > 1e-2
    # the batch losses are the means of the per-sample ones
    torch.testing.assert_close(batch["loss_router"], mixture_err.mean())
    torch.testing.assert_close(batch["loss_expert"], weighted_err.mean())

    # equality when every expert is the same (any q) ...
    same = (teacher + 0.3 * torch.randn(b, 1, 1, dtype=torch.float64))[:, None].expand(b, k, h, a).contiguous()
    mixture_err, weighted_err, _ = corde_errors(teacher, same, q)
    torch.testing.assert_close(mixture_err, weighted_err)
    torch.testing.assert_close(weighted_err, (same[:, 0] - teacher).pow(2).flatten(1).mean(-1))
    # ... and when q is one-hot (any experts): both sides are the chosen expert's error
    chosen = torch.randint(k, (b,))
    one_hot = torch.nn.functional.one_hot(chosen, k).to(torch.float64)
    mixture_err, weighted_err, _ = corde_errors(teacher, experts, one_hot)
    torch.testing.assert_close(mixture_err, weighted_err)
    torch.testing.assert_close(weighted_err, (experts[torch.arange(b), chosen] - teacher).pow(2).flatten(1).mean(-1))
