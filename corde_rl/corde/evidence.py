"""Behavioural evidence: how well each expert matches the teacher, in log space.

log r(z) = log q_psi(z|o) - ||eps_T - eps_z||^2 / (D * tau), normalised over z (r̄). The
error is measured on the noise predictions and averaged over the D chunk entries, so tau is
independent of the horizon and action size (the paper's score units, -eps / sigma_t, would
scale the error by 1 / sigma_t^2 and make tau depend on the noise level).
"""
import torch


def log_evidence(teacher_eps: torch.Tensor, expert_eps: torch.Tensor, router_probs: torch.Tensor,
                 temperature: float) -> torch.Tensor:
    """[B, ...], [B, K, ...], [B, K] -> normalised log r̄ [B, K]."""
    err = (expert_eps - teacher_eps.unsqueeze(1)).pow(2).flatten(2).mean(-1)
    log_router = torch.log(router_probs.clamp_min(torch.finfo(router_probs.dtype).tiny))
    return torch.log_softmax(log_router - err / temperature, dim=-1)
