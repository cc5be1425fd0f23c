"""The E-step and P_CE maths of CoRDE (pure functions on tensors)."""
from corde_rl.corde.energy import energy_distance, energy_score
from corde_rl.corde.evidence import evidence_from_errors, log_evidence
from corde_rl.corde.mapping import all_reduce_counts, mapping_target, mapping_update, soft_counts
from corde_rl.corde.posterior import concept_confidence, entropy, fuse_posterior, structural_prior

__all__ = ["all_reduce_counts", "concept_confidence", "energy_distance", "energy_score", "entropy", "evidence_from_errors",
           "fuse_posterior", "log_evidence", "mapping_target", "mapping_update", "soft_counts", "structural_prior"]
