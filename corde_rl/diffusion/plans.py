"""Plans between replans: what a warm-started replan starts from."""
import torch


def shift_plan(plan: torch.Tensor, executed: int) -> torch.Tensor:
    """[n, H, A] -> the plan's unexecuted rest at the front, padded with its last action."""
    rest = plan[:, executed:]
    pad = rest[:, -1:].expand(-1, plan.shape[1] - rest.shape[1], -1)
    return torch.cat([rest, pad], dim=1)
