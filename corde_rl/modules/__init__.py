"""TensorDict modules of the CoRDE pipeline (distillation and inference) with their default keys."""
from corde_rl.modules.concept_prior import ConceptPrior, ConceptPriorNet
from corde_rl.modules.diffusion_steps import NoisingStep, PolicyInputs, TeacherEps
from corde_rl.modules.experts import LoRAExpertEnsemble
from corde_rl.modules.inference import ChunkSampler, ExpertSelector, ObservationInputs
from corde_rl.modules.mapping_step import MappingUpdate
from corde_rl.modules.pipeline import make_corde_pipeline
from corde_rl.modules.routing import EvidenceScorer, PosteriorFuser, Router

__all__ = ["ChunkSampler", "ConceptPrior", "ConceptPriorNet", "EvidenceScorer", "ExpertSelector",
           "LoRAExpertEnsemble", "MappingUpdate", "NoisingStep", "ObservationInputs", "PolicyInputs", "PosteriorFuser",
           "Router", "TeacherEps", "make_corde_pipeline"]
