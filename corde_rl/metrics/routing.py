"""Routing diagnostics of the paper's ablation table.

H_route = E_o[H(q_psi(z|o))], H_post = E[H(q*)], u(z) = E_o[q_psi(z|o)], PPL = exp(H(u)).
Collapse shows as PPL near 1; healthy routing is a low H_route with a high PPL.
"""
import torch

from corde_rl.corde.posterior import entropy


def routing_diagnostics(router_probs: torch.Tensor, responsibility: torch.Tensor | None = None) -> dict:
    usage = router_probs.mean(0)
    out = {"h_route": float(entropy(router_probs).mean()), "ppl": float(torch.exp(entropy(usage))),
           "usage_min": float(usage.min()), "usage": usage.tolist()}
    if responsibility is not None:
        out["h_post"] = float(entropy(responsibility).mean())
    return out


def mapping_information(concept_probs: torch.Tensor, mapping: torch.Tensor) -> float:
    """I(c; z) / H(c) under the joint p(c) P_CE(z|c), p(c) the mean of ``concept_probs`` [B, C].

    1: every concept leans on experts of its own (P_CE recovers an assignment); 0: all rows of
    P_CE [C, K] are the same (the concepts do not shape the prior).
    """
    p_c = concept_probs.mean(0)
    joint = p_c[:, None] * mapping
    p_z = joint.sum(0)
    info = (torch.special.xlogy(joint, joint).sum() - torch.special.xlogy(p_z, p_z).sum()
            - torch.special.xlogy(p_c, p_c).sum())
    h_c = -torch.special.xlogy(p_c, p_c).sum()
    return float(info / h_c) if float(h_c) > 0 else 0.0
