"""ConceptPrior: frozen concept encoder p(c|o) + the mapping P_CE(z|c) (a buffer) -> structural prior."""
import torch
from torch import nn

from corde_rl.corde.mapping import mapping_update
from corde_rl.corde.posterior import concept_confidence, structural_prior
from corde_rl.modules.base import CoRDEModule


class ConceptPriorNet(nn.Module):
    """``encoder(observation) -> p(c|o) [B, C]`` (frozen); ``mapping`` [C, K] rows on the simplex."""

    def __init__(self, encoder: nn.Module, *, n_concepts: int, n_experts: int, mapping_init: str = "uniform",
                 init_noise: float = 0.0, generator: torch.Generator | None = None, init_peak: float = 0.5):
        super().__init__()
        enc_c = getattr(encoder, "n_concepts", n_concepts)
        if enc_c != n_concepts:
            raise ValueError(f"the concept encoder has C={enc_c} concepts but P_CE was given C={n_concepts}")
        if n_experts < 1 or n_concepts < 1:
            raise ValueError(f"need C >= 1 and K >= 1, got C={n_concepts}, K={n_experts}")
        self.encoder = encoder.eval().requires_grad_(False)
        self.n_concepts, self.n_experts = n_concepts, n_experts
        if mapping_init == "uniform":
            logits = init_noise * torch.randn(n_concepts, n_experts, generator=generator)
            mapping = torch.softmax(logits, -1)
        elif mapping_init == "identity":
            if n_concepts != n_experts:
                raise ValueError(f"an identity P_CE needs C == K, got C={n_concepts}, K={n_experts}")
            mapping = torch.eye(n_experts)
        elif mapping_init == "assignment":  # concept c leans on expert perm[c mod K]: breaks the experts' symmetry
            if n_experts > 1 and not 1.0 / n_experts < init_peak <= 1.0:  # 1/K would be a uniform P_CE
                raise ValueError(f"init_peak must be in (1/K, 1] = ({1.0 / n_experts:.3f}, 1], got {init_peak}")
            perm = torch.randperm(n_experts, generator=generator)
            chosen = perm[torch.arange(n_concepts) % n_experts]
            rest = (1.0 - init_peak) / max(n_experts - 1, 1)
            mapping = torch.full((n_concepts, n_experts), rest)
            mapping[torch.arange(n_concepts), chosen] = init_peak if n_experts > 1 else 1.0
        else:
            raise ValueError(f"mapping_init must be 'uniform', 'identity' or 'assignment', got '{mapping_init}'")
        self.register_buffer("mapping", mapping)

    def train(self, mode: bool = True):
        super().train(mode)
        self.encoder.eval()  # frozen: never back to train mode
        return self

    def forward(self, observation: torch.Tensor):
        with torch.no_grad():
            concept_probs = self.encoder(observation)
        if concept_probs.shape[-1] != self.n_concepts:
            raise ValueError(f"the encoder returned {concept_probs.shape[-1]} concepts, expected C={self.n_concepts}")
        return concept_probs, concept_confidence(concept_probs), structural_prior(concept_probs, self.mapping)

    @torch.no_grad()
    def update_mapping(self, counts: torch.Tensor, alpha: float, eta: float) -> None:
        self.mapping.copy_(mapping_update(self.mapping, counts, alpha, eta))


class ConceptPrior(CoRDEModule):
    """observation -> concept_probs [B, C], concept_confidence [B], struct_prior [B, K]."""

    def __init__(self, net: ConceptPriorNet, in_keys=("observation",),
                 out_keys=("concept_probs", "concept_confidence", "struct_prior")):
        super().__init__(net, in_keys=list(in_keys), out_keys=list(out_keys))
