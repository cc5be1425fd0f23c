"""Incremental experts: a CoRDE policy grown by K' new LoRA experts beside its K trained ones.

The grown policy predicts exactly what the old one did through experts 0..K-1 (their LoRA
weights copied), its new experts start as the teacher (B = 0, fresh A), the router keeps its
weights and gains K' outputs, and each P_CE row keeps its old columns (scaled) and gives
``new_mass`` to the new ones. Train it with ``train_corde(..., frozen_experts=K)`` so that the
old experts stay as they were.
"""
import torch

from corde_rl.modules.concept_prior import ConceptPriorNet
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.nets.router import RouterNet
from corde_rl.policies.corde import CoRDEPolicy


def grown_mapping(mapping: torch.Tensor, n_new: int, *, new_mass: float, new_peak: float,
                  generator: torch.Generator | None = None) -> torch.Tensor:
    """[C, K] -> [C, K + n_new]: old columns times 1 - new_mass; the new block of each row holds new_mass,
    ``new_peak`` of it on one new expert (concept c on new expert perm[c mod n_new]) so that the
    new experts, identical at the start, are told apart."""
    if not 0.0 < new_mass < 1.0:
        raise ValueError(f"new_mass must be in (0, 1), got {new_mass}")
    if n_new > 1 and not 1.0 / n_new < new_peak <= 1.0:
        raise ValueError(f"new_peak must be in (1/K', 1] = ({1.0 / n_new:.3f}, 1], got {new_peak}")
    n_concepts = mapping.shape[0]
    block = torch.full((n_concepts, n_new), (1.0 - new_peak) / max(n_new - 1, 1))
    chosen = torch.randperm(n_new, generator=generator)[torch.arange(n_concepts) % n_new]
    block[torch.arange(n_concepts), chosen] = new_peak if n_new > 1 else 1.0
    return torch.cat([(1.0 - new_mass) * mapping, new_mass * block.to(mapping)], dim=-1)


def grown_router(router: RouterNet, n_new: int) -> RouterNet:
    """The router with n_new more outputs: every weight copied; the new outputs' weights 0 and their
    biases the old biases' mean (so they start as likely as an average old expert everywhere)."""
    grown = RouterNet(**(router.hparams | {"n_experts": router.hparams["n_experts"] + n_new}))
    old, new = router.state_dict(), grown.state_dict()
    last = max(int(name.split(".")[1]) for name in old)  # net.<index>.weight: the output layer has the top index
    with torch.no_grad():
        for name, value in old.items():
            if name.startswith(f"net.{last}."):
                new[name].zero_()
                new[name][: value.shape[0]] = value
                if name.endswith("bias"):
                    new[name][value.shape[0]:] = value.mean()
            else:
                new[name].copy_(value)
    grown.load_state_dict(new)
    return grown.to(next(router.parameters()).device)


def grown_experts(experts: LoRAExperts, trunk: torch.nn.Module, n_new: int) -> LoRAExperts:
    """K + n_new LoRA experts on ``trunk`` (the teacher's denoiser): the first K copied from ``experts``."""
    grown = LoRAExperts(trunk, **(experts.hparams | {"n_experts": experts.n_experts + n_new}), init_b_std=0.0)
    k = experts.n_experts
    with torch.no_grad():
        for old, new in zip(experts.lora_layers, grown.lora_layers, strict=True):
            new.lora_a[:k] = old.lora_a
            new.lora_b[:k] = old.lora_b
    return grown.to(experts.lora_layers[0].lora_a.device)


def add_experts(policy: CoRDEPolicy, n_new: int, *, new_mass: float | None = None, new_peak: float = 0.8,
                generator: torch.Generator | None = None) -> CoRDEPolicy:
    """A new policy with ``n_new`` more experts (``policy`` is left as it was). ``new_mass``: each
    concept's prior mass on the new experts at the start (default K' / (K + K'))."""
    if n_new < 1:
        raise ValueError(f"n_new (K') must be >= 1, got {n_new}")
    prior = policy.prior
    if prior is None:
        raise TypeError("add_experts needs corde_rl's own ConceptPriorNet (its P_CE gains columns)")
    k = policy.experts.n_experts
    new_mass = n_new / (k + n_new) if new_mass is None else float(new_mass)
    grown_prior = ConceptPriorNet(prior.encoder, n_concepts=prior.n_concepts, n_experts=k + n_new)
    grown_prior.mapping.copy_(grown_mapping(prior.mapping.cpu(), n_new, new_mass=new_mass, new_peak=new_peak,
                                            generator=generator))
    return CoRDEPolicy(teacher=policy.teacher, experts=grown_experts(policy.experts, policy.teacher.denoiser, n_new),
                       concept_prior=grown_prior.to(prior.mapping.device), router=grown_router(policy.router_net, n_new),
                       beta=policy.beta, top_k=policy.top_k, merged=policy.merged)
