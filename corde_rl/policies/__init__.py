from corde_rl.policies.chunked import ChunkedActor, chunk_primer
from corde_rl.policies.diffusion import DiffusionPolicy

__all__ = ["ChunkedActor", "chunk_primer", "DiffusionPolicy"]
