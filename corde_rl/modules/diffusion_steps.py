"""Pipeline steps around the teacher: input normalisation, forward noising, the frozen teacher."""
import torch
from torch import nn

from corde_rl.diffusion import consistent_eps, ode_endpoint, shift_plan
from corde_rl.diffusion.plans import replanned_from
from corde_rl.modules.base import CoRDEModule
from corde_rl.utils.distributed import rand_rows, randint_rows, randn_rows_like


class _Normalise(nn.Module):
    def __init__(self, policy):
        super().__init__()
        self.policy = policy

    def forward(self, observation, action):
        self.policy.check_observation(observation)
        return self.policy.obs_normalizer.normalize(observation), self.policy.action_normalizer.normalize(action)


class PolicyInputs(CoRDEModule):
    """Raw observation / action chunk -> obs_norm, action_norm with the teacher's normalisers."""

    def __init__(self, policy, in_keys=("observation", "action"), out_keys=("obs_norm", "action_norm")):
        super().__init__(_Normalise(policy), in_keys=list(in_keys), out_keys=list(out_keys))


class _Noising(nn.Module):
    def __init__(self, policy, t_range: tuple[int, int] | None = None, fresh_step: int | None = None,
                 fresh_fraction: float = 0.0, chain_start: bool = False, replan_step: int | None = None,
                 replan_fraction: float = 0.0, replan_shift: int = 0, replan_lead=None):
        super().__init__()
        self.schedule = policy.schedule
        steps = policy.schedule.num_steps
        low, high = t_range or (0, steps)
        if not 0 <= low < high <= steps:
            raise ValueError(f"t_range must satisfy 0 <= low < high <= {steps}, got {t_range}")
        for name, fraction, step in (("fresh", fresh_fraction, fresh_step), ("replan", replan_fraction, replan_step)):
            if not 0.0 <= fraction <= 1.0:
                raise ValueError(f"{name}_fraction must be in [0, 1], got {fraction}")
            if fraction > 0 and (step is None or not 0 <= step < steps):
                raise ValueError(f"{name}_step must be in [0, {steps - 1}] when {name}_fraction > 0, got {step}")
        if fresh_fraction + replan_fraction > 1.0:
            raise ValueError(f"fresh_fraction + replan_fraction must be <= 1, got {fresh_fraction} + {replan_fraction}")
        if replan_step is not None and not 1 <= replan_shift < policy.horizon:
            raise ValueError(f"replan_shift must be in [1, horizon={policy.horizon}), got {replan_shift}")
        self.low, self.high, self.fresh_step, self.fresh_fraction = low, high, fresh_step, fresh_fraction
        self.replan_step, self.replan_fraction, self.replan_shift = replan_step, replan_fraction, replan_shift
        lead = replan_shift if replan_lead is None else replan_lead
        self.replan_lead = (lead, lead) if isinstance(lead, int) else tuple(int(v) for v in lead)
        if replan_step is not None and not 0 <= self.replan_lead[0] <= self.replan_lead[1] <= replan_shift:
            raise ValueError(f"replan_lead must be an int or a [low, high] pair in [0, replan_shift={replan_shift}], "
                             f"got {replan_lead}")
        self.chain_start, self.last_step = chain_start, steps - 1

    def forward(self, action, replan_row=None):
        t = randint_rows(self.low, self.high, n=action.shape[0], device=action.device)
        noise = randn_rows_like(action)
        noisy = self.schedule.add_noise(action, noise, t)
        if self.fresh_fraction == 0 and self.replan_fraction == 0 and replan_row is None:
            return (t, noise, noisy, t, noisy) if self.chain_start else (t, noise, noisy)
        draw = rand_rows(action.shape[0], device=action.device)
        as_rows = lambda flag: flag.reshape(-1, *([1] * (action.dim() - 1)))  # noqa: E731
        # rows shaped as a warm replan: a plan's rest, shifted and padded as ChunkedActor passes it (clamped as the
        # sampler clamps it), noised to the warm start's step. A demonstration row's chunk starts at its
        # observation: its rest runs replan_lead steps ahead of it (replanned_from; 0 is the inference shape);
        # ``replan_row`` marks rows whose action is the replaced plan itself (a rollout's)
        replan = (draw >= self.fresh_fraction) & (draw < self.fresh_fraction + self.replan_fraction)
        if replan_row is not None:
            if self.replan_step is None:
                raise ValueError("'replan_row' rows need replan_step (make_corde_pipeline's replan_start)")
            replan = replan | replan_row.reshape(replan.shape)
            draw = torch.where(replan, torch.ones_like(draw), draw)  # not also a fresh row
        if replan.any():
            t = torch.where(replan, torch.full_like(t, self.replan_step), t)
            low, high = self.replan_lead
            lead = low if low == high else randint_rows(low, high + 1, n=action.shape[0], device=action.device)
            previous = replanned_from(action, self.replan_shift, lead)
            if replan_row is not None:
                previous = torch.where(as_rows(replan_row.reshape(replan.shape)), shift_plan(action, self.replan_shift),
                                       previous)
            warm = self.schedule.add_noise(previous.clamp(-1, 1), noise, t)
            noisy = torch.where(as_rows(replan), warm, noisy)
        # rows that start a plan from noise alone, as the sampler's fresh_start does
        fresh = draw < self.fresh_fraction
        pure = lambda step: self.schedule.add_noise(torch.zeros_like(action), noise, step)  # noqa: E731
        if self.fresh_fraction > 0:
            t = torch.where(fresh, torch.full_like(t, self.fresh_step), t)
            noisy = torch.where(as_rows(fresh), pure(t), noisy)
        if not self.chain_start:
            return t, noise, noisy
        chain_t = torch.where(fresh, torch.full_like(t, self.last_step), t)
        return t, noise, noisy, chain_t, torch.where(as_rows(fresh), pure(chain_t), noisy)


CHAIN_KEYS = ("chain_timestep", "chain_start")


class NoisingStep(CoRDEModule):
    """action_norm -> timestep [B], noise, noisy_action (t uniform in ``t_range``; a ``fresh_fraction``
    of the rows instead holds pure noise at ``fresh_step``, the sampler's fresh-plan start; a
    ``replan_fraction`` holds the input of a warm replan ``replan_shift`` actions after the plan it replaces:
    H - replan_shift of the chunk's actions from ``replan_lead`` on (how far that rest runs ahead of the row's
    observation: 0 is the inference shape, replan_shift (the default) the chunk shifted; a [low, high] pair draws
    it per row), padded with the last of them, noised to ``replan_step``; rows marked ``replan_row`` hold the
    replaced plan itself, shifted as the actor shifts it).

    ``chain_start=True`` also writes where the teacher's target chain starts (``chain_timestep``,
    ``chain_start``): the row's own (t, x_t), except that a fresh row's chain starts from the same
    noise at the schedule's last step, so its target is the teacher's whole chain from pure noise.
    """

    def __init__(self, policy, *, t_range=None, fresh_step: int | None = None,
                 fresh_fraction: float = 0.0, chain_start: bool = False, replan_step: int | None = None,
                 replan_fraction: float = 0.0, replan_shift: int = 0, replan_lead=None, in_keys=("action_norm",),
                 out_keys=("timestep", "noise", "noisy_action")):
        out_keys = list(out_keys) + (list(CHAIN_KEYS) if chain_start else [])
        noising = _Noising(policy, t_range, fresh_step, fresh_fraction, chain_start, replan_step=replan_step,
                           replan_fraction=replan_fraction, replan_shift=replan_shift, replan_lead=replan_lead)
        super().__init__(noising, in_keys=list(in_keys) + ["replan_row"], out_keys=out_keys,
                         strict=False)  # replan_row: optional


class _FrozenTeacher(nn.Module):
    """Runs the teacher under no_grad in eval mode; the caller's module is held, not registered,
    so neither its requires_grad flags nor its train/eval mode are changed by this step."""

    def __init__(self, policy, target_steps: int = 1):
        super().__init__()
        if target_steps < 1:
            raise ValueError(f"target_steps must be >= 1, got {target_steps}")
        self._policy = [policy]
        self.target_steps = target_steps

    @property
    def policy(self):
        return self._policy[0]

    def _predict(self, noisy_action, observation, timestep, chain_timestep=None, chain_start=None):
        policy = self.policy
        if self.target_steps == 1:
            return policy(noisy_action, observation, timestep)
        start, start_t = (noisy_action, timestep) if chain_start is None else (chain_start, chain_timestep)
        x0 = ode_endpoint(lambda x, t: policy(x, observation, t), policy.schedule, x_t=start, t=start_t,
                          n_steps=self.target_steps, prediction_type=policy.prediction_type,
                          clip=policy.clip_sample)
        return consistent_eps(policy.schedule, noisy_action, timestep, x0)

    def forward(self, noisy_action, observation, timestep, chain_timestep=None, chain_start=None):
        was_training = self.policy.training
        self.policy.eval()
        try:
            with torch.no_grad():
                return self._predict(noisy_action, observation, timestep, chain_timestep, chain_start)
        finally:
            self.policy.train(was_training)


class TeacherEps(CoRDEModule):
    """noisy_action, obs_norm, timestep -> teacher_eps (frozen, no gradient).

    ``target_steps = 1``: the teacher's own noise prediction (plain score matching, the paper's
    target). ``target_steps = n > 1``: the epsilon that jumps from x_t straight to the end of the
    teacher's n-step deterministic (DDIM) chain from x_t, so that a student matching it denoises
    in one step what the teacher needs n for (trajectory distillation). ``chain_start=True``: the
    chain starts from ``chain_start`` at ``chain_timestep`` (NoisingStep's), the epsilon still
    jumps from the row's own x_t (needs target_steps > 1).
    """

    def __init__(self, policy, target_steps: int = 1, *, chain_start: bool = False,
                 in_keys=("noisy_action", "obs_norm", "timestep"), out_keys=("teacher_eps",)):
        if chain_start and target_steps < 2:
            raise ValueError(f"chain_start needs target_steps >= 2 (a teacher chain), got {target_steps}")
        in_keys = list(in_keys) + (list(CHAIN_KEYS) if chain_start else [])
        super().__init__(_FrozenTeacher(policy, target_steps), in_keys=in_keys, out_keys=list(out_keys))
