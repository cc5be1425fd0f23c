"""The energy score: a strictly proper scoring rule between a set of samples and draws of a target.

ES(P, y) = E||X - y|| - 1/2 E||X - X'||, X, X' ~ P independent. Its expectation over y ~ Q is smallest
exactly at P = Q (Gneiting & Raftery, 2007), so a one-call generator x = f(noise) that minimises it learns
the target's whole distribution, where a squared error would learn its mean (a blurred plan). Per row, with
m samples x_i of P and n draws y_j of Q, the unbiased estimate is

    ES = 1/(m n) sum_ij ||x_i - y_j|| - 1/(2 m (m - 1)) sum_{i != i'} ||x_i - x_i'||  (>= 0, triangle inequality).

ES keeps the target's own spread, 1/2 E||Y - Y'||, at a perfect match. The energy distance
D = 2 E||X - Y|| - E||X - X'|| - E||Y - Y'|| = 2 ES - E||Y - Y'|| removes it: D >= 0, zero exactly when P = Q (Székely
& Rizzo), so it says how far an expert is from the teacher where ES barely tells the experts apart.
"""
import torch


def pairwise_distances(a: torch.Tensor, b: torch.Tensor, *, same: bool = False) -> torch.Tensor:
    """[..., m, D], [..., n, D] -> Euclidean distances [..., m, n] with a finite gradient everywhere (``same``:
    ``b`` is ``a``, whose zero diagonal gets no gradient)."""
    squared = (a.unsqueeze(-2) - b.unsqueeze(-3)).pow(2).sum(-1).clamp_min(torch.finfo(a.dtype).eps ** 2)
    if not same:
        return squared.sqrt()
    eye = torch.eye(a.shape[-2], dtype=torch.bool, device=a.device)
    return torch.where(eye, torch.zeros_like(squared), squared.sqrt())


def energy_score(samples: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """samples [..., m, D] (m >= 2), targets [..., n, D] (leading dims broadcast) -> the estimate above [...]."""
    m = samples.shape[-2]
    if m < 2:
        raise ValueError(f"the energy score needs at least 2 samples per row (its spread term), got {m}")
    if samples.shape[-1] != targets.shape[-1]:
        raise ValueError(f"samples and targets differ in size: {samples.shape[-1]} against {targets.shape[-1]}")
    cross = pairwise_distances(samples, targets).mean((-2, -1))
    spread = pairwise_distances(samples, samples, same=True).sum((-2, -1)) / (m * (m - 1))
    return cross - 0.5 * spread


def energy_distance(samples: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """samples [..., m, D] (m >= 2), targets [..., n, D] (n >= 2) -> the unbiased estimate of D above [...] (it can
    fall below 0 by sampling error)."""
    n = targets.shape[-2]
    if n < 2:
        raise ValueError(f"the energy distance needs at least 2 target draws per row (their spread), got {n}")
    spread = pairwise_distances(targets, targets, same=True).sum((-2, -1)) / (n * (n - 1))
    return 2 * energy_score(samples, targets) - spread
