"""Inference steps: observation normalisation, expert selection and chunk sampling.

With the training pipeline's ``ConceptPrior`` and ``Router`` they make the inference policy:

    observation -> ObservationInputs obs_norm
                -> ConceptPrior      concept_probs, concept_confidence, struct_prior
                -> Router            router_logits, router_probs
                -> ExpertSelector    expert_index [B, k], expert_weights [B, k]
                -> ChunkSampler      action_plan [B, H, A] (raw units)

``ChunkSampler`` also serves policies without routing (the teacher, VDD): it then reads only the
observation (and ``warm_chunk`` for a warm-started replan).
"""
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from corde_rl.diffusion import SAMPLERS
from corde_rl.modules.base import CoRDEModule
from corde_rl.utils.generator import SeededGenerator


class _NormaliseObservation(nn.Module):
    def __init__(self, policy):
        super().__init__()
        self._policy = [policy]  # not a submodule: the policy owns its normaliser

    def forward(self, observation):
        policy = self._policy[0]
        policy.check_observation(observation)
        return policy.obs_normalizer.normalize(observation)


class ObservationInputs(CoRDEModule):
    """observation (raw history [B, n_obs, O]) -> obs_norm, with ``policy``'s normaliser."""

    def __init__(self, policy, in_keys=("observation",), out_keys=("obs_norm",)):
        super().__init__(_NormaliseObservation(policy), in_keys=list(in_keys), out_keys=list(out_keys))


def check_beta(beta: float) -> float:
    if beta < 0:
        raise ValueError(f"beta must be >= 0, got {beta}")
    return float(beta)


def selection_logits(router_logits: torch.Tensor, struct_prior: torch.Tensor, beta: float) -> torch.Tensor:
    """h~ = h_psi + beta log p_struct: the logits CoRDE routes by (paper Alg. 2)."""
    tiny = torch.finfo(router_logits.dtype).tiny
    return router_logits + beta * torch.log(struct_prior.clamp_min(tiny))


class _Select(nn.Module):
    def __init__(self, beta: float, top_k: int):
        super().__init__()
        check_beta(beta)
        if top_k < 1:
            raise ValueError(f"top_k must be >= 1, got {top_k}")
        self.beta, self.top_k = float(beta), int(top_k)

    def forward(self, router_logits, struct_prior):
        if self.top_k > router_logits.shape[-1]:
            raise ValueError(f"top_k={self.top_k} exceeds the K={router_logits.shape[-1]} experts")
        probs = torch.softmax(selection_logits(router_logits, struct_prior, self.beta), -1)
        weights, index = probs.topk(self.top_k, dim=-1)
        return index, weights / weights.sum(-1, keepdim=True)


class ExpertSelector(CoRDEModule):
    """router_logits, struct_prior -> expert_index [B, k], expert_weights [B, k] (paper Alg. 2):
    the top-k of softmax(h + beta log p_struct), weights renormalised over the k."""

    def __init__(self, beta: float = 1.0, top_k: int = 1, in_keys=("router_logits", "struct_prior"),
                 out_keys=("expert_index", "expert_weights")):
        super().__init__(_Select(beta, top_k), in_keys=list(in_keys), out_keys=list(out_keys))

    @property
    def beta(self) -> float:
        return self.module.beta

    @beta.setter
    def beta(self, value: float) -> None:
        self.module.beta = check_beta(value)

    @property
    def top_k(self) -> int:
        return self.module.top_k


def check_fraction(value, what: str):
    if value is not None and not 0.0 < float(value) <= 1.0:
        raise ValueError(f"{what} must be in (0, 1] or None, got {value}")
    return None if value is None else float(value)


class ChunkSampler(TensorDictModuleBase):
    """observation [, warm_chunk] [, expert_index, expert_weights] -> action_plan [B, H, A].

    ``policy.sample_chunk(observation, **sampling)`` draws the plan (``policy.sample_routed`` with
    ``routed=True``, for the selected experts). ``nfe``: denoising steps (None: the whole chain);
    ``fresh_start``: the noise level a plan without a warm chunk starts from; ``warm_start``: the
    level a ``warm_chunk`` (the rest of the previous plan, when the actor passes one) is noised to;
    ``refine_start``: one more call that re-noises the new plan to that level with fresh noise and
    jumps back (consistency-style two-step sampling: one extra network call per plan); ``fresh_nfe``: the
    denoising steps of a plan without a warm chunk (None: ``nfe``; e.g. 2 ancestral steps, whose middle
    step adds the reverse SDE's noise, where warm replans take 1).
    A ``plan_noise`` entry [B, H, A] (an actor's held noise) replaces the chain's first noise draw.
    The random generator is this module's own; ``manual_seed`` makes a rollout reproducible.
    """

    def __init__(self, policy, *, nfe: int | None = None, sampler: str = "ancestral", fresh_start: float | None = None,
                 warm_start: float | None = None, refine_start: float | None = None, routed: bool = False,
                 fresh_nfe: int | None = None, observation_key="observation", plan_key="action_plan"):
        super().__init__()
        for name, value in (("nfe", nfe), ("fresh_nfe", fresh_nfe)):
            if value is not None and int(value) < 1:
                raise ValueError(f"{name} must be >= 1 or None, got {value}")
        self.fresh_nfe = None if fresh_nfe is None else int(fresh_nfe)
        if sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {SAMPLERS}, got '{sampler}'")
        self.policy = policy
        self.nfe, self.sampler = None if nfe is None else int(nfe), sampler
        self.fresh_start = check_fraction(fresh_start, "fresh_start")
        self.warm_start = check_fraction(warm_start, "warm_start")
        self.refine_start = check_fraction(refine_start, "refine_start")
        self.routed, self.observation_key, self.plan_key = routed, observation_key, plan_key
        self.in_keys = [observation_key] + (["expert_index", "expert_weights"] if routed else [])
        self.out_keys = [plan_key]
        self._generator = SeededGenerator()

    def manual_seed(self, seed: int | None) -> None:
        self._generator.manual_seed(seed)

    def sampling(self, device, warm: bool) -> dict:
        nfe = self.nfe if warm or self.fresh_nfe is None else self.fresh_nfe
        return dict(nfe=nfe, sampler=self.sampler, generator=self._generator.get(device),
                    warm_start=self.warm_start if warm else None, fresh_start=self.fresh_start)

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td.get(self.observation_key)
        warm = td.get("warm_chunk", None)
        if warm is not None and self.warm_start is None:
            raise ValueError("a warm_chunk was passed but this sampler has warm_start=None")
        noise = td.get("plan_noise", None)
        plan = self._draw(td, obs, self.sampling(obs.device, warm is not None) | {"warm_chunk": warm, "noise": noise})
        if self.refine_start is not None:
            refine = dict(nfe=1, sampler=self.sampler, generator=self._generator.get(obs.device),
                          warm_start=self.refine_start, fresh_start=None, warm_chunk=plan)
            plan = self._draw(td, obs, refine)
        return td.set(self.plan_key, plan)

    def _draw(self, td, obs, kwargs):
        if self.routed:
            return self.policy.sample_routed(obs, td.get("expert_index"), td.get("expert_weights"), **kwargs)
        return self.policy.sample_chunk(obs, **kwargs)
