"""Plans between replans: what a warm-started replan starts from."""
import torch


def shift_plan(plan: torch.Tensor, executed: int) -> torch.Tensor:
    """[n, H, A] -> the plan's unexecuted rest at the front, padded with its last action."""
    rest = plan[:, executed:]
    pad = rest[:, -1:].expand(-1, plan.shape[1] - rest.shape[1], -1)
    return torch.cat([rest, pad], dim=1)


def replanned_from(chunk: torch.Tensor, executed: int, lead: int | torch.Tensor = 0) -> torch.Tensor:
    """[n, H, A] a chunk anchored at a replan's own step -> the warm plan that replan starts from when the plan it
    replaces was made ``executed`` steps earlier: the chunk's actions ``lead .. lead + H - executed - 1``, padded
    with the last of them. ``lead`` (an int, or [n] per row, in [0, executed]) is how far that rest runs ahead of
    the replan's observation: 0 is the inference shape (``shift_plan`` of the plan made ``executed`` steps
    earlier), ``executed`` is this chunk itself shifted (``shift_plan(chunk, executed)``)."""
    n, horizon = chunk.shape[:2]
    lead = torch.as_tensor(lead, device=chunk.device).expand(n)
    if ((lead < 0) | (lead > executed)).any():
        raise ValueError(f"lead must be in [0, executed={executed}], got {lead.unique().tolist()}")
    kept = lead[:, None] + torch.arange(horizon - executed, device=chunk.device)
    index = torch.cat([kept, kept[:, -1:].expand(n, executed)], dim=1)
    return torch.gather(chunk, 1, index[..., None].expand(-1, -1, chunk.shape[2]))
