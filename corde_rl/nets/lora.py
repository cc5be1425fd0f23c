"""K LoRA adapters on one frozen Linear, applied in one batched pass.

``W_z = W_0 + (alpha / r) B_z A_z`` with ``A [K, r, d_in]`` and ``B [K, d_out, r]``. The
layer runs in one of three ways, set by its ``routing`` state (see ``LoRAExperts.routing``):

- ``None`` (ensemble): the input carries all K experts as its leading dim, [K, ..., d_in];
- a tensor [N] (routed): the input is [N, ..., d_in] and row n uses expert ``expert_index[n]``
  (top-k inference flattens the k selected experts into N);
- routed with ``merged=True``: the same, through precomputed merged weights ``W_z``.

``single_expert`` (an int, set with a routed index whose rows all pick that expert) lets the
layer skip the per-row gathers: one plain ``F.linear`` with ``W_z`` when merged, so top-1
inference at batch 1 costs what the teacher's own layer does. Rows on several experts, merged, are
sorted by expert first (``groups``): one plain ``F.linear`` per expert on its slice, no gathered weights.
"""
import math

import torch
import torch.nn.functional as F
from torch import nn


class RoutingState:
    """Which experts the rows of the next pass use: ``index`` [N] (None: the ensemble), ``single``
    (an int when every row uses that one expert), ``groups`` ((expert, start, end) slices when the rows are
    sorted by expert, merged: ``LoRAExperts.trunk_routed``). A plain object, so setting it costs nothing."""

    __slots__ = ("index", "single", "groups")

    def __init__(self):
        self.index: torch.Tensor | None = None
        self.single: int | None = None
        self.groups: list[tuple[int, int, int]] | None = None


class BatchedLoRALinear(nn.Module):
    def __init__(self, base: nn.Linear, *, n_experts: int, rank: int, alpha: float, init_b_std: float = 0.0):
        super().__init__()
        d_out, d_in = base.weight.shape
        if n_experts < 1:
            raise ValueError(f"n_experts must be >= 1, got {n_experts}")
        if not 1 <= rank <= min(d_in, d_out):
            raise ValueError(f"LoRA rank must be in [1, min(d_in, d_out) = {min(d_in, d_out)}], got {rank}")
        self.base = base.requires_grad_(False)
        self.n_experts, self.rank, self.scale = n_experts, rank, alpha / rank
        self.lora_a = nn.Parameter(torch.empty(n_experts, rank, d_in).uniform_(-1, 1) / math.sqrt(d_in))
        self.lora_b = nn.Parameter(torch.randn(n_experts, d_out, rank) * init_b_std)
        self.routing = RoutingState()  # shared by all layers of one LoRAExperts (set once per pass)
        self.merged_weight: torch.Tensor | None = None  # [K, d_out, d_in] while merged
        self.merged_views: list[torch.Tensor] = []  # merged_weight[z] per expert, no indexing per call

    @property
    def merged(self) -> bool:
        return self.merged_weight is not None

    def merge(self) -> None:
        """Caches W_0 + scale B_z A_z for every expert (for routed top-1 inference)."""
        with torch.no_grad():
            self.merged_weight = self.base.weight + self.delta_weight()
        self.merged_views = [w.clone() for w in self.merged_weight.unbind(0)]  # plain tensors: cheaper dispatch

    def unmerge(self) -> None:
        self.merged_weight, self.merged_views = None, []

    def delta_weight(self) -> torch.Tensor:
        """[K, d_out, d_in] = scale * B_z A_z."""
        return self.scale * torch.bmm(self.lora_b, self.lora_a)

    @property
    def expert_index(self) -> torch.Tensor | None:
        return self.routing.index

    @property
    def single_expert(self) -> int | None:
        return self.routing.single

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = self.routing.single
        if z is not None:  # every row on one expert: no gathers (the batch-1 inference path)
            if self.merged_views:
                return F.linear(x, self.merged_views[z], self.base.bias)
            return self.base(x) + self.scale * F.linear(F.linear(x, self.lora_a[z]), self.lora_b[z])
        groups = self.routing.groups
        if groups is not None:  # rows sorted by expert: one plain matmul per expert, on its contiguous slice
            return torch.cat([F.linear(x[s:e], self.merged_views[z], self.base.bias) for z, s, e in groups])
        idx = self.routing.index
        lead = x.shape[:-1]
        if idx is None:
            if x.shape[0] != self.n_experts:
                raise ValueError(f"ensemble input must lead with K={self.n_experts} experts, got shape {list(x.shape)}")
            flat = x.reshape(self.n_experts, -1, x.shape[-1])
            a, b = self.lora_a, self.lora_b
        else:
            if x.shape[0] != idx.shape[0]:
                raise ValueError(f"routed input has {x.shape[0]} rows but expert_index has {idx.shape[0]}")
            flat = x.reshape(idx.shape[0], -1, x.shape[-1])
            if self.merged:
                weight = self.merged_weight[idx]
                out = torch.baddbmm(self.base.bias[None, None], flat, weight.transpose(1, 2))
                return out.reshape(*lead, -1)
            a, b = self.lora_a[idx], self.lora_b[idx]
        delta = torch.bmm(torch.bmm(flat, a.transpose(1, 2)), b.transpose(1, 2))
        return self.base(x) + self.scale * delta.reshape(*lead, -1)
