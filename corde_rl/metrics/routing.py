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
