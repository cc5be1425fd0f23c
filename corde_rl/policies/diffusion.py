"""Diffusion policy: a denoiser trunk, its noise schedule and the normalisers, self-contained.

``hparams`` (plain dict) plus ``state_dict`` rebuild it exactly (see ``corde_rl.utils.checkpoint``).
"""
import copy

import torch
from torch import nn

from corde_rl.data.normalizer import Normalizer
from corde_rl.diffusion import PREDICTION_TYPES, NoiseSchedule, sample
from corde_rl.nets.denoisers import make_denoiser
from corde_rl.utils.registry import register_kind


@register_kind("diffusion_policy")
class DiffusionPolicy(nn.Module):
    def __init__(self, *, obs_dim: int, action_dim: int, horizon: int = 16, n_obs_steps: int = 2,
                 n_action_steps: int = 8, denoiser: dict | None = None, num_diffusion_steps: int = 100,
                 schedule: str = "cosine", prediction_type: str = "epsilon", clip_sample: float = 1.0):
        super().__init__()
        if not 1 <= n_action_steps <= horizon:
            raise ValueError(f"n_action_steps must be in [1, horizon={horizon}], got {n_action_steps}")
        if prediction_type not in PREDICTION_TYPES:
            raise ValueError(f"prediction_type must be one of {PREDICTION_TYPES}, got '{prediction_type}'")
        denoiser = dict(denoiser or {"kind": "transformer"})
        self.hparams = dict(obs_dim=obs_dim, action_dim=action_dim, horizon=horizon, n_obs_steps=n_obs_steps,
                            n_action_steps=n_action_steps, denoiser=copy.deepcopy(denoiser),
                            num_diffusion_steps=num_diffusion_steps, schedule=schedule,
                            prediction_type=prediction_type, clip_sample=clip_sample)
        self.obs_dim, self.action_dim, self.horizon = obs_dim, action_dim, horizon
        self.n_obs_steps, self.n_action_steps = n_obs_steps, n_action_steps
        self.prediction_type, self.clip_sample = prediction_type, clip_sample
        kind = denoiser.pop("kind")
        self.denoiser = make_denoiser(kind, action_dim=action_dim, obs_dim=obs_dim, horizon=horizon,
                                      n_obs_steps=n_obs_steps, **denoiser)
        self.schedule = NoiseSchedule(num_diffusion_steps, schedule)
        self.obs_normalizer = Normalizer(obs_dim)
        self.action_normalizer = Normalizer(action_dim)

    def set_normalizers(self, observation: torch.Tensor, action: torch.Tensor) -> None:
        self.obs_normalizer.load_state_dict(Normalizer.fit(observation).state_dict())
        self.action_normalizer.load_state_dict(Normalizer.fit(action).state_dict())

    def check_observation(self, observation: torch.Tensor) -> None:
        want = (self.n_obs_steps, self.obs_dim)
        if observation.dim() < 3 or tuple(observation.shape[-2:]) != want:
            raise ValueError(f"observation has shape {list(observation.shape)}, expected [B, {want[0]}, {want[1]}]")

    def forward(self, noisy_action: torch.Tensor, observation: torch.Tensor, timestep: torch.Tensor) -> torch.Tensor:
        """Model output (epsilon or sample) for normalised inputs."""
        return self.denoiser(noisy_action, observation, timestep)

    @torch.no_grad()
    def sample_chunk(self, observation: torch.Tensor, *, nfe: int | None = None, sampler: str = "ancestral",
                     generator: torch.Generator | None = None, warm_chunk: torch.Tensor | None = None,
                     warm_start: float | None = None, fresh_start: float | None = None,
                     noise: torch.Tensor | None = None) -> torch.Tensor:
        """Raw observation history [B, n_obs, O] -> raw action chunk [B, horizon, A].

        ``warm_chunk`` (raw [B, horizon, A], e.g. the unexecuted rest of the previous plan) with
        ``warm_start`` in (0, 1]: start the reverse chain from that plan noised to the fraction
        ``warm_start`` of the schedule. ``fresh_start`` in (0, 1]: a plan without a warm chunk
        starts from pure noise scaled to that fraction of the schedule (the zero chunk, noised),
        not from the last step, where one epsilon step is ill-conditioned. NFE counts the steps taken.
        ``noise`` (normalised units, [B, horizon, A]) is the chain's first noise draw, when given.
        """
        return self.sample_with(self, observation, nfe=nfe, sampler=sampler, generator=generator, warm_chunk=warm_chunk,
                                warm_start=warm_start, fresh_start=fresh_start, noise=noise)

    def start_step(self, fraction: float, what: str = "fraction") -> int:
        """The schedule step a chain started at ``fraction`` of the schedule begins from."""
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"{what} must be in (0, 1], got {fraction}")
        return self.schedule.step_at(fraction)

    @torch.no_grad()
    def sample_with(self, model, observation: torch.Tensor, *, nfe: int | None = None, sampler: str = "ancestral",
                    generator: torch.Generator | None = None, warm_chunk: torch.Tensor | None = None,
                    warm_start: float | None = None, fresh_start: float | None = None,
                    noise: torch.Tensor | None = None) -> torch.Tensor:
        """``sample_chunk`` with another predictor ``model(noisy_action, obs_norm, timestep)`` (e.g.
        a routed mixture of experts) in place of this policy's denoiser; same schedule, normalisers."""
        self.check_observation(observation)
        obs = self.obs_normalizer.normalize(observation)
        shape = (obs.shape[0], self.horizon, self.action_dim)
        if nfe is not None and nfe < 1:
            raise ValueError(f"nfe must be >= 1 or None (the whole chain), got {nfe}")
        nfe = self.schedule.num_steps if nfe is None else nfe
        x_init = t_start = None
        if warm_chunk is not None:
            if warm_start is None:
                raise ValueError("warm_start must be in (0, 1] with a warm_chunk, got None")
            t_start = self.start_step(warm_start, "warm_start")
            x_init = self.action_normalizer.normalize(warm_chunk).clamp(-1, 1)
        elif fresh_start is not None:
            t_start = self.start_step(fresh_start, "fresh_start")
            x_init = obs.new_zeros(shape)
        if t_start is not None:
            nfe = min(nfe, t_start + 1)
        x = sample(lambda x_t, t: model(x_t, obs, t), self.schedule, shape=shape,
                   nfe=nfe, sampler=sampler, prediction_type=self.prediction_type, clip=self.clip_sample,
                   generator=generator, device=obs.device, x_init=x_init, t_start=t_start, noise=noise)
        return self.action_normalizer.unnormalize(x)

    def make_planner(self, *, nfe: int | None = None, sampler: str = "ancestral", fresh_start: float | None = None,
                     warm_start: float | None = None, refine_start: float | None = None, fresh_nfe: int | None = None):
        """observation [, warm_chunk] -> action_plan: this policy's chunk sampler as a TensorDict module."""
        from corde_rl.modules.inference import ChunkSampler

        return ChunkSampler(self, nfe=nfe, sampler=sampler, fresh_start=fresh_start, warm_start=warm_start,
                            refine_start=refine_start, fresh_nfe=fresh_nfe)

    def predict_action(self, observation: torch.Tensor, **kwargs) -> tuple[torch.Tensor, torch.Tensor]:
        """(the executed slice [B, n_action_steps, A], the full chunk [B, horizon, A])."""
        chunk = self.sample_chunk(observation, **kwargs)
        return chunk[:, : self.n_action_steps], chunk
