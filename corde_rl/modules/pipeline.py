"""The CoRDE distillation step as one TensorDictSequential, built from a CoRDEPolicy's own modules.

    observation, action (raw, from the demo replay buffer)
      -> PolicyInputs       obs_norm, action_norm
      -> ConceptPrior       concept_probs, concept_confidence, struct_prior   (policy.concept_prior)
      -> Router             router_logits, router_probs                       (policy.router)
      -> NoisingStep        timestep, noise, noisy_action
      -> TeacherEps         teacher_eps (the teacher's epsilon, or its n-step DDIM endpoint as an epsilon)
      -> LoRAExpertEnsemble expert_eps
      -> EvidenceScorer     log_evidence
      -> PosteriorFuser     responsibility, guidance_lambda
then CoRDELoss reads responsibility, expert_eps, teacher_eps, router_logits, and the
``MappingUpdate`` hook reads concept_probs and responsibility.
"""
from tensordict.nn import TensorDictSequential

from corde_rl.modules.diffusion_steps import NoisingStep, PolicyInputs, TeacherEps
from corde_rl.modules.energy_steps import EnergyEvidence, ExpertJumps, StudentStarts
from corde_rl.modules.experts import LoRAExpertEnsemble
from corde_rl.modules.inference import ObservationInputs
from corde_rl.modules.routing import EvidenceScorer, PosteriorFuser

FRESH_TARGETS = ("fresh_start", "pure_noise")


def make_corde_pipeline(policy, *, lambda_max: float = 4.0, lambda_mode: str = "confidence",
                        evidence_temperature: float = 0.1, relative_evidence: bool = False,
                        score_evidence: bool = False, target_steps: int = 1,
                        fresh_start: float | None = None, fresh_fraction: float = 0.0,
                        fresh_target: str = "fresh_start", replan_fraction: float = 0.0,
                        replan_start: float = 0.2, replan_shift: int = 4, replan_lead=None) -> TensorDictSequential:
    """``policy``: a CoRDEPolicy (its teacher, concept prior, router and experts are used as they are).

    Timesteps are drawn below the fresh-plan start step (the whole chain without ``fresh_start``);
    ``fresh_fraction`` of the rows start from pure noise at that step, as fresh plans do at inference.
    ``score_evidence``: the evidence in the paper's score units (errors / sigma_t^2, summed over entries).
    ``fresh_target``: where a fresh row's teacher chain starts: ``fresh_start`` (the row's own noisy
    input) or ``pure_noise`` (the same noise at the last step: the teacher's whole chain, so the
    one-step student's fresh plans match the teacher's plans from noise, not from a truncated start).
    ``replan_fraction`` of the rows are shaped as a warm replan ``replan_shift`` actions after the plan it
    replaces (that plan's rest padded with its last action, noised to ``replan_start`` of the schedule, as
    ``ChunkedActor`` with ``warm_start=replan_start`` passes it), the rest running ``replan_lead`` steps ahead of
    the row's observation (None: replan_shift, the chunk itself shifted; 0: the inference shape; a [low, high]
    pair: drawn per row; NoisingStep); their target is the teacher's chain from it.
    A batch's ``replan_row`` [B] (optional) marks rows whose ``action`` is a plan of the student's own rollouts
    (``corde_rl.training.on_policy``): replan rows too, whatever the fractions.
    """
    if fresh_target not in FRESH_TARGETS:
        raise ValueError(f"fresh_target must be one of {FRESH_TARGETS}, got '{fresh_target}'")
    chain = fresh_target == "pure_noise"
    teacher = policy.teacher
    fresh_step = None if fresh_start is None else teacher.start_step(float(fresh_start), "fresh_start")
    t_range = None if fresh_step is None else (0, fresh_step + 1)
    replan_step = teacher.start_step(float(replan_start), "replan_start")  # also for batches' own replan_row rows
    return TensorDictSequential(
        PolicyInputs(teacher),
        policy.concept_prior,
        policy.router,
        NoisingStep(teacher, t_range=t_range, fresh_step=fresh_step, fresh_fraction=fresh_fraction, chain_start=chain,
                    replan_step=replan_step, replan_fraction=replan_fraction, replan_shift=replan_shift,
                    replan_lead=replan_lead),
        TeacherEps(teacher, target_steps, chain_start=chain),
        LoRAExpertEnsemble(policy.experts),
        EvidenceScorer(evidence_temperature, relative_evidence,
                       score_schedule=teacher.schedule if score_evidence else None),
        PosteriorFuser(lambda_max, lambda_mode),
    )


def make_corde_energy_pipeline(policy, *, lambda_max: float = 4.0, lambda_mode: str = "confidence",
                               evidence_temperature: float = 0.1, relative_evidence: bool = True, samples: int = 4,
                               warm_start: float = 0.3, fresh_start: float = 0.8,
                               evidence: str = "score") -> TensorDictSequential:
    """The E-step of the distributional distillation, on rows of a teacher-plan bank
    (``corde_rl.training.teacher_plans``: observation, start_plan, fresh_row, teacher_plans):

        observation -> ObservationInputs obs_norm
                    -> ConceptPrior      concept_probs, concept_confidence, struct_prior
                    -> Router            router_logits, router_probs
        start_plan  -> StudentStarts     student_noisy [B, m, H, A] (a replan's start noised to ``warm_start``,
                                         a fresh plan's noise at ``fresh_start``), student_timestep
                    -> ExpertJumps       expert_plans [B, K, m, H, A] (each expert's one-call plans)
                    -> EnergyEvidence    log_evidence (``evidence``: each expert's energy score or distance),
                                         expert_energy (energy scores against teacher_plans)
                    -> PosteriorFuser    responsibility, guidance_lambda
    then ``CoRDEEnergyLoss`` reads responsibility, expert_energy, router_logits; ``MappingUpdate`` as before.
    """
    teacher = policy.teacher
    return TensorDictSequential(
        ObservationInputs(teacher),
        policy.concept_prior,
        policy.router,
        StudentStarts(teacher, samples=samples, warm_step=teacher.start_step(float(warm_start), "replan_start"),
                      fresh_step=teacher.start_step(float(fresh_start), "fresh_start")),
        ExpertJumps(policy),
        EnergyEvidence(evidence_temperature, relative_evidence, measure=evidence),
        PosteriorFuser(lambda_max, lambda_mode),
    )
