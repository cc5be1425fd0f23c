"""The P_CE M-step as a hook of the training loop (no gradient, after each optimiser step)."""
import torch

from corde_rl.corde.mapping import all_reduce_counts, soft_counts


class MappingUpdate:
    """``hook(td, step)``: P_CE <- (1 - eta) P_CE + eta P_hat from the batch's soft counts
    N[c, z] = sum_i p(c|o_i) q*(z|o_i, a_i) (summed over data-parallel ranks), Dirichlet ``alpha``.

    P_CE is held for the first ``warmup`` steps, so that the experts first specialise under it.
    """

    def __init__(self, prior, *, alpha: float = 0.1, eta: float = 0.05, warmup: int = 0,
                 concept_key="concept_probs", responsibility_key="responsibility"):
        if alpha <= 0 or not 0.0 <= eta <= 1.0 or warmup < 0:
            raise ValueError(f"need alpha > 0, eta in [0, 1], warmup >= 0; got {alpha}, {eta}, {warmup}")
        self.prior, self.alpha, self.eta, self.warmup = prior, float(alpha), float(eta), int(warmup)
        self.concept_key, self.responsibility_key = concept_key, responsibility_key

    @torch.no_grad()
    def __call__(self, td, step: int) -> None:
        counts = all_reduce_counts(soft_counts(td.get(self.concept_key), td.get(self.responsibility_key).detach()))
        if step >= self.warmup:
            self.prior.update_mapping(counts, self.alpha, self.eta)
