"""The CoRDE distillation step as one TensorDictSequential, built in one place.

    observation, action (raw, from the demo replay buffer)
      -> PolicyInputs       obs_norm, action_norm
      -> ConceptPrior       concept_probs, concept_confidence, struct_prior
      -> Router             router_logits, router_probs
      -> NoisingStep        timestep, noise, noisy_action
      -> TeacherEps         teacher_eps (the teacher's epsilon, or its n-step DDIM endpoint as an epsilon)
      -> LoRAExpertEnsemble expert_eps
      -> EvidenceScorer     log_evidence
      -> PosteriorFuser     responsibility, guidance_lambda
then CoRDELoss reads responsibility, expert_eps, teacher_eps, router_logits.
"""
from tensordict.nn import TensorDictSequential

from corde_rl.modules.concept_prior import ConceptPrior, ConceptPriorNet
from corde_rl.modules.diffusion_steps import NoisingStep, PolicyInputs, TeacherEps
from corde_rl.modules.experts import LoRAExpertEnsemble
from corde_rl.modules.routing import EvidenceScorer, PosteriorFuser, Router
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.nets.router import RouterNet
from corde_rl.policies.diffusion import DiffusionPolicy


def make_corde_pipeline(teacher: DiffusionPolicy, prior: ConceptPriorNet, experts: LoRAExperts,
                        router: RouterNet, lambda_max: float, evidence_temperature: float,
                        t_range=None, target_steps: int = 1, fresh_step: int | None = None,
                        fresh_fraction: float = 0.0, relative_evidence: bool = False,
                        lambda_mode: str = "confidence") -> TensorDictSequential:
    if prior.n_experts != experts.n_experts:
        raise ValueError(f"P_CE has K={prior.n_experts} experts but the ensemble has K={experts.n_experts}")
    return TensorDictSequential(
        PolicyInputs(teacher),
        ConceptPrior(prior),
        Router(router, in_keys=("obs_norm",)),
        NoisingStep(teacher, t_range, fresh_step, fresh_fraction),
        TeacherEps(teacher, target_steps),
        LoRAExpertEnsemble(experts),
        EvidenceScorer(evidence_temperature, relative_evidence),
        PosteriorFuser(lambda_max, lambda_mode),
    )
