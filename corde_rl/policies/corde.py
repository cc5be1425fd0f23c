"""CoRDE inference (paper Algorithm 2): state-only routing, then a top-k mixture of LoRA experts.

h~(o) = h_psi(o) + beta log p_struct(z|o); the top-k experts of softmax(h~) (weights
renormalised over the k) are chosen once per chunk, and every denoising step uses the mixture
sum_k w_k eps_k. With top_k = 1 and ``merged=True`` the single expert runs through merged weights.
"""
import torch
from torch import nn

from corde_rl.modules.concept_prior import ConceptPriorNet
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.nets.router import RouterNet
from corde_rl.policies.diffusion import DiffusionPolicy


class CoRDEPolicy(nn.Module):
    def __init__(self, teacher: DiffusionPolicy, experts: LoRAExperts, router: RouterNet, prior: ConceptPriorNet,
                 beta: float = 1.0, top_k: int = 1, merged: bool = False):
        super().__init__()
        if beta < 0:
            raise ValueError(f"beta must be >= 0, got {beta}")
        if not 1 <= top_k <= experts.n_experts:
            raise ValueError(f"top_k must be in [1, K={experts.n_experts}], got {top_k}")
        if merged and top_k != 1:
            raise ValueError("merged weights serve top-1 routing only (top_k=1)")
        self.teacher, self.experts, self.router, self.prior = teacher, experts, router, prior
        self.beta, self.top_k, self.merged = beta, top_k, merged
        self.n_obs_steps, self.n_action_steps = teacher.n_obs_steps, teacher.n_action_steps
        self.horizon, self.action_dim = teacher.horizon, teacher.action_dim

    def train(self, mode: bool = True):
        super().train(mode)
        if mode:
            self.experts.unmerge()  # merged weights are rebuilt at the next sample in eval mode
        return self

    @property
    def hparams(self) -> dict:
        """Everything ``build_corde_policy`` needs to rebuild this policy (weights come from the state dict)."""
        from corde_rl.utils.checkpoint import kind_of

        return dict(teacher=self.teacher.hparams, encoder_kind=kind_of(self.prior.encoder),
                    encoder=self.prior.encoder.hparams, n_concepts=self.prior.n_concepts,
                    experts=self.experts.hparams, router=self.router.hparams, beta=self.beta, top_k=self.top_k,
                    merged=self.merged)

    def route(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw history [B, n, O] -> (expert index [B, k], weights [B, k])."""
        _, _, struct_prior = self.prior(observation)
        logits = self.router(self.teacher.obs_normalizer.normalize(observation))
        logits = logits + self.beta * torch.log(struct_prior.clamp_min(torch.finfo(logits.dtype).tiny))
        probs = torch.softmax(logits, -1)
        weights, index = probs.topk(self.top_k, dim=-1)
        return index, weights / weights.sum(-1, keepdim=True)

    @torch.no_grad()
    def sample_chunk(self, observation: torch.Tensor, nfe: int | None = None, sampler: str = "ancestral",
                     generator: torch.Generator | None = None, warm_chunk=None, warm_start=None,
                     fresh_start=None) -> torch.Tensor:
        if self.merged and not self.experts.merged:
            self.experts.merge()  # from the current LoRA weights; .train() drops them again
        index, weights = self.route(observation)

        def mixture(noisy_action, obs_norm, timestep):
            eps = self.experts.forward_routed(noisy_action, obs_norm, timestep, index)
            return (weights[..., None, None] * eps).sum(1)

        return self.teacher.sample_with(mixture, observation, nfe, sampler, generator, warm_chunk, warm_start,
                                        fresh_start)


def build_corde_policy(teacher: dict, encoder_kind: str, encoder: dict, n_concepts: int, experts: dict,
                       router: dict, beta: float = 1.0, top_k: int = 1, merged: bool = False) -> CoRDEPolicy:
    """A CoRDEPolicy of the given shape (untrained weights) from ``CoRDEPolicy.hparams``."""
    from corde_rl.utils.checkpoint import KINDS

    trunk = DiffusionPolicy(**teacher)
    prior = ConceptPriorNet(KINDS[encoder_kind](**encoder), n_concepts, experts["n_experts"])
    return CoRDEPolicy(trunk, LoRAExperts(trunk.denoiser, **experts), RouterNet(**router), prior, beta, top_k, merged)
