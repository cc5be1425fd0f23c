"""Pipeline steps of the distributional (energy) distillation: the inputs a one-call plan starts from, every
expert's one-call plans from them, and the energy-score evidence.

A bank row (``corde_rl.training.teacher_plans``) holds an observation, the plan a replan starts from
(``start_plan``; zeros for a fresh plan, ``fresh_row``) and n plans the teacher's own sampler drew from that
input. Each row gets m draws of the student's input noise, so each expert's m one-call plans are samples of its
plan distribution for that input, scored against the teacher's n by the energy score.
"""
import torch
from torch import nn

from corde_rl.corde import energy_distance, energy_score, evidence_from_errors
from corde_rl.modules.base import CoRDEModule
from corde_rl.utils.distributed import randn_rows


class _StudentStarts(nn.Module):
    def __init__(self, policy, samples: int, warm_step: int, fresh_step: int):
        super().__init__()
        if samples < 2:
            raise ValueError(f"the energy score needs >= 2 student samples per row, got {samples}")
        self.schedule, self.samples = policy.schedule, int(samples)
        self.warm_step, self.fresh_step = int(warm_step), int(fresh_step)

    def forward(self, start_plan, fresh_row):
        fresh = fresh_row.reshape(-1).bool()
        t = torch.where(fresh, torch.full_like(fresh, self.fresh_step, dtype=torch.long),
                        torch.full_like(fresh, self.warm_step, dtype=torch.long))
        noise = randn_rows((start_plan.shape[0], self.samples, *start_plan.shape[1:]), device=start_plan.device,
                           dtype=start_plan.dtype)
        start = torch.where(fresh.reshape(-1, 1, 1), torch.zeros_like(start_plan), start_plan)
        return self.schedule.add_noise(start.unsqueeze(1), noise, t), t


class StudentStarts(CoRDEModule):
    """start_plan [B, H, A] (normalised), fresh_row [B] -> student_noisy [B, m, H, A], student_timestep [B]: as
    ``OneCallPlanner`` starts a plan: a replan's start noised to ``warm_step``, a fresh plan pure noise at
    ``fresh_step``, m independent noises per row."""

    def __init__(self, policy, *, samples: int, warm_step: int, fresh_step: int,
                 in_keys=("start_plan", "fresh_row"), out_keys=("student_noisy", "student_timestep")):
        super().__init__(_StudentStarts(policy, samples, warm_step, fresh_step), in_keys=list(in_keys),
                         out_keys=list(out_keys))


class _ExpertJumps(nn.Module):
    def __init__(self, policy):
        super().__init__()
        self.experts, self._teacher = policy.experts, [policy.teacher]

    def forward(self, student_noisy, obs_norm, student_timestep):
        teacher = self._teacher[0]
        rows, m = student_noisy.shape[:2]
        x = student_noisy.flatten(0, 1)
        t = student_timestep.repeat_interleave(m)
        out = self.experts(x, obs_norm.repeat_interleave(m, 0), t)  # [B m, K, H, A]
        k = out.shape[1]
        x0 = teacher.schedule.split_prediction(out, x.unsqueeze(1).expand_as(out), t[:, None].expand(-1, k),
                                               teacher.prediction_type)[0]
        return x0.reshape(rows, m, *x0.shape[1:]).transpose(1, 2)  # [B, K, m, H, A]


class ExpertJumps(CoRDEModule):
    """student_noisy, obs_norm, student_timestep -> expert_plans [B, K, m, H, A]: each expert's one-call plan
    (one jump to a clean chunk, normalised, unclipped so that the score's gradient reaches every sample)."""

    def __init__(self, policy, in_keys=("student_noisy", "obs_norm", "student_timestep"), out_keys=("expert_plans",)):
        super().__init__(_ExpertJumps(policy), in_keys=list(in_keys), out_keys=list(out_keys))


EVIDENCE_MEASURES = ("score", "distance")


class _EnergyEvidence(nn.Module):
    def __init__(self, temperature: float, relative: bool, measure: str = "score"):
        super().__init__()
        if temperature <= 0:
            raise ValueError(f"the evidence temperature must be > 0, got {temperature}")
        if measure not in EVIDENCE_MEASURES:
            raise ValueError(f"the energy evidence measure must be one of {EVIDENCE_MEASURES}, got '{measure}'")
        self.temperature, self.relative, self.measure = temperature, relative, measure

    def forward(self, teacher_plans, expert_plans, router_probs):
        targets = teacher_plans.flatten(2).unsqueeze(1)
        score = energy_score(expert_plans.flatten(3), targets)  # [B, K]
        with torch.no_grad():  # distance: 0 at a perfect match (the score keeps the teacher's spread there)
            err = score if self.measure == "score" else energy_distance(expert_plans.flatten(3), targets).clamp_min(0)
        log_r = evidence_from_errors(err.detach(), router_probs=router_probs.detach(), temperature=self.temperature,
                                     relative=self.relative)
        return log_r, score


class EnergyEvidence(CoRDEModule):
    """teacher_plans [B, n, H, A], expert_plans, router_probs -> log_evidence [B, K] (no gradient) and expert_energy
    [B, K]: each expert's energy score against the teacher's plans (with gradient, the M-step's). The evidence reads
    ``measure``: that score, or the energy distance (clipped at 0). Per row both are mostly sampling noise at m = 4
    (docs/corde_development.md, "One step by the energy score"); the distance's is the larger."""

    def __init__(self, temperature: float = 0.1, relative: bool = True, *, measure: str = "score",
                 in_keys=("teacher_plans", "expert_plans", "router_probs"), out_keys=("log_evidence", "expert_energy")):
        super().__init__(_EnergyEvidence(temperature, relative, measure), in_keys=list(in_keys),
                         out_keys=list(out_keys))
