"""CoRDE's one-call plan on plain tensors: the planner ``CoRDEPolicy.make_planner`` returns for top-1 routing
at one network call per plan (+ 1 to refine).

The same plan as the TensorDict pipeline (ObservationInputs -> ConceptPrior -> Router -> ExpertSelector ->
ChunkSampler), the same noise from the same generator, with none of its per-plan plumbing: the observation
normalised once, the expert chosen by the selector's rule (top-1 of softmax(h_psi + beta log p_struct); or,
with ``fused``, the argmax of the policy's ``fused_router``, one small net distilled from that rule),
one pass of the chosen experts' merged weights, and the one-step DDIM jump from scalars computed once.
``ChunkedActor`` calls ``plan`` directly, so a replan builds no TensorDict. A fresh plan of ``fresh_nfe`` > 1
calls runs the routed chain (``CoRDEPolicy.sample_routed``) on the chosen experts.
"""
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from corde_rl.modules.inference import check_fraction
from corde_rl.utils.generator import SeededGenerator


class OneCallPlanner(TensorDictModuleBase):
    """observation [, warm_chunk] [, plan_noise] -> action_plan [B, H, A] for a top-1 ``CoRDEPolicy``."""

    def __init__(self, policy, *, fresh_start: float | None = None, warm_start: float | None = None,
                 refine_start: float | None = None, fresh_nfe: int | None = None, sampler: str = "ddim",
                 fused: bool | None = None, observation_key="observation", plan_key="action_plan"):
        super().__init__()
        if policy.top_k != 1:
            raise ValueError(f"the one-call planner serves top-1 routing, the policy has top_k={policy.top_k}")
        if fused and policy.fused_router is None:
            raise ValueError("fused=True needs a policy with a fused_router (distill.fuse_steps > 0)")
        self.fused = policy.fused_router is not None if fused is None else bool(fused)  # None: fused when it has one
        if fresh_nfe is not None and int(fresh_nfe) < 1:
            raise ValueError(f"fresh_nfe must be >= 1 or None, got {fresh_nfe}")
        self.policy, self.sampler = policy, sampler
        self.fresh_nfe = None if fresh_nfe is None else int(fresh_nfe)
        self.fresh_start = check_fraction(fresh_start, "fresh_start")
        self.warm_start = check_fraction(warm_start, "warm_start")
        self.refine_start = check_fraction(refine_start, "refine_start")
        self.observation_key, self.plan_key = observation_key, plan_key
        self.in_keys, self.out_keys = [observation_key], [plan_key]
        self._generator = SeededGenerator()
        self._levels: dict = {}

    def manual_seed(self, seed: int | None) -> None:
        self._generator.manual_seed(seed)

    def _alpha_bar(self, fraction: float | None) -> tuple[int, float]:
        """(step, alpha-bar) of a chain started at ``fraction`` (None: the last step), computed once per level."""
        if fraction not in self._levels:
            schedule = self.policy.teacher.schedule
            step = schedule.num_steps - 1 if fraction is None else self.policy.teacher.start_step(fraction)
            self._levels[fraction] = step, float(schedule.alpha_bar(torch.tensor(step)))
        return self._levels[fraction]

    def expert(self, observation: torch.Tensor, obs_norm: torch.Tensor) -> torch.Tensor:
        """[B] the top-1 expert for each row: the fused router's (when the planner uses one), else the exact rule's."""
        policy = self.policy
        if self.fused:
            return policy.fused_router(obs_norm).argmax(-1)
        concept_probs = policy.prior.encoder(observation)
        struct = concept_probs @ policy.prior.mapping
        index, _ = policy.selector.module(policy.router_net(obs_norm), struct)  # the selector's own rule
        return index[:, 0]

    def _jump(self, x_init, obs_norm, index, level: float | None, noise) -> torch.Tensor:
        """One call from ``x_init`` (None: pure noise) noised to ``level`` straight to a clean plan (normalised)."""
        teacher = self.policy.teacher
        step, ab = self._alpha_bar(level)
        if noise is None:
            noise = torch.randn(obs_norm.shape[0], teacher.horizon, teacher.action_dim,
                                generator=self._generator.get(obs_norm.device), device=obs_norm.device)
        signal, spread = ab ** 0.5, (1 - ab) ** 0.5
        x = noise if x_init is None else torch.add(spread * noise, x_init, alpha=signal)
        t = torch.full((x.shape[0],), step, device=x.device, dtype=torch.long)
        experts = self.policy.experts
        out = experts.trunk_routed(x, obs_norm, t, index)
        if teacher.prediction_type == "epsilon":  # the schedule's split_prediction, on the level's scalars
            x0 = torch.add(x, out, alpha=-spread).div_(signal)
        else:
            x0 = teacher.schedule.split_prediction(out, x, t, teacher.prediction_type)[0]
        return x0 if teacher.clip_sample is None else x0.clamp_(-teacher.clip_sample, teacher.clip_sample)

    @torch.no_grad()
    def plan(self, observation: torch.Tensor, warm_chunk: torch.Tensor | None = None,
             noise: torch.Tensor | None = None) -> torch.Tensor:
        """Raw history [B, n, O] (+ the rest of the previous plan, raw) -> a raw plan [B, H, A]."""
        policy, teacher = self.policy, self.policy.teacher
        if policy.merged and not policy.experts.merged:
            policy.experts.merge()
        teacher.check_observation(observation)
        obs_norm = teacher.obs_normalizer.normalize(observation)
        index = self.expert(observation, obs_norm)
        if warm_chunk is not None:
            if self.warm_start is None:
                raise ValueError("a warm_chunk was passed but this planner has warm_start=None")
            x_init = teacher.action_normalizer.normalize(warm_chunk).clamp(-1, 1)
            x = self._jump(x_init, obs_norm, index, self.warm_start, noise)
        elif self.fresh_nfe not in (None, 1):
            chain = policy.sample_routed(observation, index[:, None], torch.ones_like(index[:, None], dtype=obs_norm.dtype),
                                         nfe=self.fresh_nfe, sampler=self.sampler, fresh_start=self.fresh_start,
                                         generator=self._generator.get(obs_norm.device), noise=noise)
            x = teacher.action_normalizer.normalize(chain)
        elif self.fresh_start is not None:
            x = self._jump(torch.zeros_like(obs_norm[:, :1, :1]), obs_norm, index, self.fresh_start, noise)
        else:
            x = self._jump(None, obs_norm, index, None, noise)
        if self.refine_start is not None:
            x = self._jump(x, obs_norm, index, self.refine_start, None)
        return teacher.action_normalizer.unnormalize(x)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        plan = self.plan(td.get(self.observation_key), td.get("warm_chunk", None), td.get("plan_noise", None))
        return td.set(self.plan_key, plan)
