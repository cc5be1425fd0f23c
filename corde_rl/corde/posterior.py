"""The E-step maths of CoRDE (paper eqs. struct_prior, qstar), in log space.

q*(z) ∝ r̄(z)^(1/(1+λ)) · p_struct(z)^(λ/(1+λ)) is the minimiser over the simplex of
KL(q || r̄) + λ KL(q || p_struct); λ(o) = λ_max · γ(o), γ(o) = 1 - H(p(c|o)) / log C.
"""
import math

import torch


def entropy(p: torch.Tensor, dim: int = -1) -> torch.Tensor:
    return -(torch.special.xlogy(p, p)).sum(dim)


def concept_confidence(concept_probs: torch.Tensor) -> torch.Tensor:
    """γ(o) in [0, 1]: 1 for a one-hot p(c|o), 0 for the uniform one."""
    n = concept_probs.shape[-1]
    if n == 1:
        return torch.ones(concept_probs.shape[:-1], dtype=concept_probs.dtype, device=concept_probs.device)
    return (1 - entropy(concept_probs) / math.log(n)).clamp(0.0, 1.0)


def structural_prior(concept_probs: torch.Tensor, mapping: torch.Tensor) -> torch.Tensor:
    """p_struct(z|o) = sum_c p(c|o) P_CE(z|c); ``mapping`` is [C, K] with rows on the simplex."""
    return concept_probs @ mapping


def _scaled(weight: torch.Tensor, log_p: torch.Tensor) -> torch.Tensor:
    # weight * log_p with 0 * (-inf) = 0, so a zero weight ignores impossible entries
    return torch.where(weight == 0, torch.zeros_like(log_p), weight * log_p)


def fuse_posterior(log_evidence: torch.Tensor, log_struct_prior: torch.Tensor, guidance_lambda: torch.Tensor
                   ) -> torch.Tensor:
    """log q* [B, K] from normalised log r̄ [B, K], log p_struct [B, K] and λ [B] (λ may be inf)."""
    lam = guidance_lambda.unsqueeze(-1).to(log_evidence.dtype)
    w_evidence = 1.0 / (1.0 + lam)
    w_struct = torch.where(torch.isinf(lam), torch.ones_like(lam), lam * w_evidence)
    logits = _scaled(w_evidence, log_evidence) + _scaled(w_struct, log_struct_prior)
    return torch.log_softmax(logits, dim=-1)
