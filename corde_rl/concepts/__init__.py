"""Label-free concept encoders p(c|o), trained on demonstrations alone, then frozen."""
from corde_rl.concepts.autocgp import AutoCGPEncoder
from corde_rl.concepts.himacon import HiMaConEncoder
from corde_rl.concepts.reference import OracleConcepts, UniformConcepts
from corde_rl.concepts.training import train_autocgp, train_himacon

__all__ = ["AutoCGPEncoder", "HiMaConEncoder", "OracleConcepts", "UniformConcepts", "train_autocgp", "train_himacon"]
