"""M-step 3: the concept -> expert mapping P_CE(z|c) from Dirichlet-smoothed soft counts, with EMA.

The counts are a plain sum over samples, so under data parallelism each rank computes its
own and they are summed (``torch.distributed.all_reduce``) before ``mapping_update``.
"""
import torch
import torch.distributed as dist


def soft_counts(concept_probs: torch.Tensor, responsibility: torch.Tensor) -> torch.Tensor:
    """N[c, z] = sum_i p(c|o_i) q*(z|o_i, a_i)."""
    return concept_probs.transpose(-1, -2) @ responsibility


def all_reduce_counts(counts: torch.Tensor) -> torch.Tensor:
    """Sums the counts over data-parallel ranks (a no-op without an initialised process group)."""
    if dist.is_available() and dist.is_initialized():
        counts = counts.clone()
        dist.all_reduce(counts, op=dist.ReduceOp.SUM)
    return counts


def mapping_target(counts: torch.Tensor, alpha: float) -> torch.Tensor:
    """P̂(z|c) = (N[c, z] + α) / (sum_z' N[c, z'] + K α)."""
    k = counts.shape[-1]
    return (counts + alpha) / (counts.sum(-1, keepdim=True) + k * alpha)


def mapping_update(mapping: torch.Tensor, counts: torch.Tensor, alpha: float, eta: float) -> torch.Tensor:
    """P_CE <- (1 - η) P_CE + η P̂; rows stay on the simplex."""
    return (1 - eta) * mapping + eta * mapping_target(counts, alpha)
