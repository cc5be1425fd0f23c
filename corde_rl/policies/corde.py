"""CoRDE inference (paper Algorithm 2) through the same TensorDict modules as distillation.

The policy holds the pipeline's ``ConceptPrior`` and ``Router`` modules; ``routing_pipeline()``
chains them with ``ObservationInputs`` and an ``ExpertSelector`` (h~ = h_psi + beta log p_struct,
top-k, renormalised weights), ``make_planner()`` adds the ``ChunkSampler``. Swapping
``policy.router`` (or ``policy.concept_prior``, ``policy.selector``) changes the distillation
pipeline built from this policy and inference alike. Every denoising step of a plan uses the
mixture sum_k w_k eps_k of the chosen experts; with top_k = 1 and ``merged=True`` the single
expert runs through merged weights. A ``fused_router`` (``corde_rl.training.fuse_routing``: one small net
distilled from the exact rule) routes the one-call planner without the concept encoder.
"""
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torch import nn

from corde_rl.modules.concept_prior import ConceptPrior, ConceptPriorNet
from corde_rl.modules.inference import ChunkSampler, ExpertSelector, ObservationInputs
from corde_rl.modules.routing import Router
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.policies.diffusion import DiffusionPolicy
from corde_rl.utils.registry import kind_of, register_kind


def _as_module(part, wrap, what: str) -> TensorDictModuleBase:
    if isinstance(part, TensorDictModuleBase):
        return part
    if isinstance(part, nn.Module):
        return wrap(part)
    raise TypeError(f"{what} must be a TensorDict module or an nn.Module, got {type(part).__name__}")


class CoRDEPolicy(nn.Module):
    def __init__(self, *, teacher: DiffusionPolicy, experts: LoRAExperts, concept_prior, router, beta: float = 1.0,
                 top_k: int = 1, merged: bool = False, fused_router: nn.Module | None = None):
        super().__init__()
        if not 1 <= top_k <= experts.n_experts:
            raise ValueError(f"top_k must be in [1, K={experts.n_experts}], got {top_k}")
        if merged and top_k != 1:
            raise ValueError("merged weights serve top-1 routing only (top_k=1)")
        self.teacher, self.experts = teacher, experts
        self.concept_prior = _as_module(concept_prior, ConceptPrior, "concept_prior")
        self.router = _as_module(router, Router, "router")
        prior = self.prior
        if prior is not None and prior.n_experts != experts.n_experts:
            raise ValueError(f"P_CE has K={prior.n_experts} experts but the ensemble has K={experts.n_experts}")
        self.inputs = ObservationInputs(teacher)
        self.selector = ExpertSelector(beta, top_k)
        self.merged = merged
        self.fused_router = fused_router  # obs_norm -> h~ (approximately); None: the exact rule everywhere
        self.n_obs_steps, self.n_action_steps = teacher.n_obs_steps, teacher.n_action_steps
        self.horizon, self.action_dim, self.obs_dim = teacher.horizon, teacher.action_dim, teacher.obs_dim

    @property
    def prior(self) -> ConceptPriorNet | None:
        """The concept prior's net (encoder + P_CE), when it is corde_rl's own."""
        net = getattr(self.concept_prior, "module", None)
        return net if isinstance(net, ConceptPriorNet) else None

    @property
    def router_net(self) -> nn.Module:
        """The router's net, when the router is corde_rl's ``Router`` (needed to checkpoint the policy)."""
        net = getattr(getattr(self.router, "module", None), "net", None)
        if net is None or not hasattr(net, "hparams"):
            # not AttributeError: nn.Module.__getattr__ would hide this message behind another one
            raise TypeError(f"policy.router is a {type(self.router).__name__} without a RouterNet: routing and "
                            "distillation work, but checkpoints need corde_rl's Router(RouterNet)")
        return net

    @property
    def beta(self) -> float:
        return self.selector.beta

    @beta.setter
    def beta(self, value: float) -> None:
        self.selector.beta = value

    @property
    def top_k(self) -> int:
        return self.selector.top_k

    def check_observation(self, observation: torch.Tensor) -> None:
        self.teacher.check_observation(observation)

    def train(self, mode: bool = True):
        super().train(mode)
        if mode:
            self.experts.unmerge()  # merged weights are rebuilt at the next sample in eval mode
        return self

    @property
    def hparams(self) -> dict:
        """Everything ``build_corde_policy`` needs to rebuild this policy (weights come from the state dict)."""
        prior = self.prior
        if prior is None:
            raise ValueError("only a policy with corde_rl's own ConceptPriorNet can be checkpointed")
        return dict(teacher=self.teacher.hparams, encoder_kind=kind_of(prior.encoder), encoder=prior.encoder.hparams,
                    n_concepts=prior.n_concepts, experts=self.experts.hparams, router=self.router_net.hparams,
                    beta=self.beta, top_k=self.top_k, merged=self.merged,
                    fused_router=None if self.fused_router is None else self.fused_router.hparams)

    def routing_pipeline(self) -> TensorDictSequential:
        """observation -> obs_norm, concept_probs, ..., router_logits, expert_index, expert_weights."""
        return TensorDictSequential(self.inputs, self.concept_prior, self.router, self.selector)

    @property
    def one_call_ready(self) -> bool:
        """Whether ``OneCallPlanner`` computes what the routing pipeline does: top-1 over corde_rl's own concept
        prior, router and selector (a swapped-in module keeps the TensorDict pipeline)."""
        router = getattr(self.router, "module", None)
        return (self.top_k == 1 and self.prior is not None and type(self.concept_prior) is ConceptPrior
                and type(self.router) is Router and getattr(router, "encode", 0) is None
                and hasattr(getattr(router, "net", None), "hparams") and type(self.selector) is ExpertSelector)

    def make_planner(self, *, nfe: int | None = None, sampler: str = "ancestral", fresh_start: float | None = None,
                     warm_start: float | None = None, refine_start: float | None = None, fresh_nfe: int | None = None,
                     one_call: bool = True, fused: bool | None = None):
        """observation [, warm_chunk] -> ... -> action_plan: the routing pipeline and the routed chunk sampler;
        at one call per plan (``nfe=1``, any sampler: one step adds no noise) and top-1 routing, with
        ``one_call``, the same plans from ``OneCallPlanner`` (plain tensors; ``fresh_nfe`` calls for a fresh plan),
        routed by the ``fused_router`` when the policy has one (``fused=False``: the exact rule; the TensorDict
        pipeline always routes by the exact rule)."""
        if one_call and nfe == 1 and self.one_call_ready:
            from corde_rl.policies.one_call import OneCallPlanner

            return OneCallPlanner(self, fresh_start=fresh_start, warm_start=warm_start, refine_start=refine_start,
                                  fresh_nfe=fresh_nfe, sampler=sampler, fused=fused)
        if fused:
            raise ValueError("fused routing serves the one-call planner only (nfe=1, top-1, corde_rl's own modules)")
        return TensorDictSequential(*self.routing_pipeline(), ChunkSampler(
            self, nfe=nfe, sampler=sampler, fresh_start=fresh_start, warm_start=warm_start, refine_start=refine_start,
            fresh_nfe=fresh_nfe, routed=True))

    def selection_logits(self, observation: torch.Tensor, obs_norm: torch.Tensor) -> torch.Tensor:
        """The exact rule's h~ = h_psi(o) + beta log(p(c|o) P_CE) [B, K] (corde_rl's own prior and router)."""
        from corde_rl.modules.inference import selection_logits

        prior = self.prior
        if prior is None:
            raise TypeError("selection_logits needs corde_rl's own ConceptPriorNet as the concept prior")
        struct = prior.encoder(observation) @ prior.mapping
        return selection_logits(self.router_net(obs_norm), struct, self.beta)

    @torch.no_grad()
    def route(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw history [B, n, O] -> (expert index [B, k], weights [B, k]), through the routing pipeline."""
        td = self.routing_pipeline()(TensorDict({"observation": observation}, batch_size=observation.shape[:1]))
        return td.get("expert_index"), td.get("expert_weights")

    @torch.no_grad()
    def route_fused(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(index [B, 1], weights [B, 1]) of the ``fused_router``: the one-call planner's routing."""
        if self.fused_router is None:
            raise ValueError("this policy has no fused_router (distill.fuse_steps > 0 builds one)")
        index = self.fused_router(self.teacher.obs_normalizer.normalize(observation)).argmax(-1, keepdim=True)
        return index, torch.ones_like(index, dtype=observation.dtype)

    @torch.no_grad()
    def sample_routed(self, observation: torch.Tensor, expert_index: torch.Tensor, expert_weights: torch.Tensor,
                      **sampling) -> torch.Tensor:
        """A plan from the mixture of the given experts (what the planner's ChunkSampler calls)."""
        if self.merged and not self.experts.merged:
            self.experts.merge()  # from the current LoRA weights; .train() drops them again

        def mixture(noisy_action, obs_norm, timestep):
            eps = self.experts.forward_routed(noisy_action, obs_norm, timestep, expert_index)
            return (expert_weights[..., None, None] * eps).sum(1)

        return self.teacher.sample_with(mixture, observation, **sampling)

    @torch.no_grad()
    def sample_chunk(self, observation: torch.Tensor, **sampling) -> torch.Tensor:
        """Raw history -> raw plan: routed, then sampled (``sampling`` as for ``DiffusionPolicy.sample_chunk``)."""
        index, weights = self.route(observation)
        return self.sample_routed(observation, index, weights, **sampling)


@register_kind("corde")
def build_corde_policy(*, teacher: dict, encoder_kind: str, encoder: dict, n_concepts: int, experts: dict,
                       router: dict, beta: float = 1.0, top_k: int = 1, merged: bool = False,
                       fused_router: dict | None = None) -> CoRDEPolicy:
    """A CoRDEPolicy of the given shape (untrained weights) from ``CoRDEPolicy.hparams``."""
    from corde_rl.nets.router import RouterNet
    from corde_rl.utils.registry import builder

    trunk = DiffusionPolicy(**teacher)
    prior = ConceptPriorNet(builder(encoder_kind)(**encoder), n_concepts=n_concepts,
                            n_experts=experts["n_experts"])
    return CoRDEPolicy(teacher=trunk, experts=LoRAExperts(trunk.denoiser, **experts), concept_prior=prior,
                       router=RouterNet(**router), beta=beta, top_k=top_k, merged=merged,
                       fused_router=None if fused_router is None else RouterNet(**fused_router))
