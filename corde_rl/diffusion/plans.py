"""Plans between replans: what a warm-started replan starts from."""
import torch


def shift_plan(plan: torch.Tensor, executed: int) -> torch.Tensor:
    """[n, H, A] -> the plan's unexecuted rest at the front, padded with its last action."""
    rest = plan[:, executed:]
    pad = rest[:, -1:].expand(-1, plan.shape[1] - rest.shape[1], -1)
    return torch.cat([rest, pad], dim=1)


def replanned_from(chunk: torch.Tensor, executed: int) -> torch.Tensor:
    """[n, H, A] a chunk anchored at a replan's own step -> the warm plan that replan starts from when the plan was
    made ``executed`` steps earlier with these actions: ``shift_plan`` of that plan, i.e. this chunk's first
    H - executed actions padded with the last of them (aligned with the replan's observation)."""
    kept = chunk[:, :chunk.shape[1] - executed]
    return torch.cat([kept, kept[:, -1:].expand(-1, executed, -1)], dim=1)
