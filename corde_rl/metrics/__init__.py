"""Task entropy, routing diagnostics, concept agreement, expert usage and pictures."""
from corde_rl.metrics.concepts import normalized_mutual_information
from corde_rl.metrics.entropy import mode_histogram, task_entropy
from corde_rl.metrics.routing import routing_diagnostics

__all__ = ["mode_histogram", "normalized_mutual_information", "routing_diagnostics", "task_entropy"]
