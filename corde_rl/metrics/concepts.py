"""Agreement between two labelings of the same samples (concepts vs the demonstrator's phases)."""
import torch


def normalized_mutual_information(a: torch.Tensor, b: torch.Tensor) -> float:
    """NMI = I(a; b) / ((H(a) + H(b)) / 2) for integer labels [N]; 1 when either is constant and both are."""
    if a.shape != b.shape or a.dim() != 1:
        raise ValueError(f"labelings must be two 1-d tensors of one length, got {list(a.shape)} and {list(b.shape)}")
    _, a = torch.unique(a, return_inverse=True)
    _, b = torch.unique(b, return_inverse=True)
    joint = torch.zeros(int(a.max()) + 1, int(b.max()) + 1, dtype=torch.float64)
    joint.index_put_((a, b), torch.ones(len(a), dtype=torch.float64), accumulate=True)
    joint /= joint.sum()
    pa, pb = joint.sum(1), joint.sum(0)
    h = lambda p: float(-(torch.special.xlogy(p, p)).sum())  # noqa: E731
    mi = float((torch.special.xlogy(joint, joint).sum() - torch.special.xlogy(pa, pa).sum()
                - torch.special.xlogy(pb, pb).sum()))
    denom = (h(pa) + h(pb)) / 2
    return 1.0 if denom == 0 else mi / denom
