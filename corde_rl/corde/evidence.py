"""Behavioural evidence: how well each expert matches the teacher, in log space.

log r(z) = log q_psi(z|o) - ||eps_T - eps_z||^2 / (D * tau), normalised over z (r̄). The
error is measured on the noise predictions and averaged over the D chunk entries, so tau is
independent of the horizon and action size (the paper's score units, -eps / sigma_t, would
scale the error by 1 / sigma_t^2 and make tau depend on the noise level).

With ``relative=True`` each sample's errors are divided by their mean over the K experts, so
tau reads "nats per 100 % error difference": the evidence stays informative as the experts'
absolute errors shrink during training and across noise levels (absolute errors of ~1e-3
over tau = 0.1 would leave r̄ uniform).

With ``noise_var`` = sigma_t^2 [B] the error is the paper's, in score units: ||u_T - u_z||^2 with
u = -eps / sigma_t, i.e. D * err / sigma_t^2 (tau = 1 is the paper's r = q exp(-||u_T - u_z||^2)).
"""
import torch


def log_evidence(teacher_eps: torch.Tensor, expert_eps: torch.Tensor, *, router_probs: torch.Tensor,
                 temperature: float, relative: bool = False, noise_var: torch.Tensor | None = None) -> torch.Tensor:
    """[B, ...], [B, K, ...], [B, K] (, sigma_t^2 [B]) -> normalised log r̄ [B, K]."""
    err = (expert_eps - teacher_eps.unsqueeze(1)).pow(2).flatten(2).mean(-1)
    if noise_var is not None:  # score units: sum over the D entries of (eps error / sigma_t)^2
        err = err * expert_eps[0, 0].numel() / noise_var.reshape(-1, 1).clamp_min(torch.finfo(err.dtype).tiny)
    return evidence_from_errors(err, router_probs=router_probs, temperature=temperature, relative=relative)


def evidence_from_errors(err: torch.Tensor, *, router_probs: torch.Tensor, temperature: float,
                         relative: bool = False) -> torch.Tensor:
    """Each expert's error [B, K] (>= 0: a squared error, an energy score) -> normalised log r̄ [B, K]."""
    if relative:
        err = err / err.mean(-1, keepdim=True).clamp_min(torch.finfo(err.dtype).tiny)
    log_router = torch.log(router_probs.clamp_min(torch.finfo(router_probs.dtype).tiny))
    return torch.log_softmax(log_router - err / temperature, dim=-1)
