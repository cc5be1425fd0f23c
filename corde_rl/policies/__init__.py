"""Policies (teacher, CoRDE, VDD) and the chunked actor that runs any of them in a TorchRL collector."""
from corde_rl.policies.actor import make_actor
from corde_rl.policies.chunked import ChunkedActor, chunk_primer
from corde_rl.policies.corde import CoRDEPolicy, build_corde_policy
from corde_rl.policies.diffusion import DiffusionPolicy
from corde_rl.policies.vdd import VDDPolicy

__all__ = ["ChunkedActor", "CoRDEPolicy", "DiffusionPolicy", "VDDPolicy", "build_corde_policy", "chunk_primer",
           "make_actor"]
