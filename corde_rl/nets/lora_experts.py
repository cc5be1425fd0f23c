"""K experts sharing one frozen denoiser trunk, differing only by LoRA adapters."""
import contextlib
import copy

import torch
from torch import nn

from corde_rl.nets.attention import Attention, FeedForward
from corde_rl.nets.lora import BatchedLoRALinear, RoutingState

ATTENTION_PROJECTIONS = ("q", "k", "v", "out")
MLP_PROJECTIONS = ("fc1", "fc2")


class LoRAExperts(nn.Module):
    """Wraps a deep copy of ``trunk`` (frozen); LoRA on every attention projection, optionally the MLPs.

    ``forward(noisy_action [B, H, A], observation [B, n, O], timestep [B])`` returns every
    expert's prediction [B, K, H, A] in one batched pass; ``forward_routed(..., expert_index
    [B, k])`` only the selected experts' [B, k, H, A].
    """

    def __init__(self, trunk: nn.Module, *, n_experts: int, rank: int = 4, alpha: float = 8.0,
                 lora_mlp: bool = False, init_b_std: float = 0.0):
        super().__init__()
        if n_experts < 1:
            raise ValueError(f"n_experts (K) must be >= 1, got {n_experts}")
        self.n_experts = n_experts
        self.hparams = dict(n_experts=n_experts, rank=rank, alpha=alpha, lora_mlp=lora_mlp)
        self.trunk = copy.deepcopy(trunk).requires_grad_(False)
        targets = [(m, ATTENTION_PROJECTIONS) for m in self.trunk.modules() if isinstance(m, Attention)]
        if lora_mlp:
            targets += [(m, MLP_PROJECTIONS) for m in self.trunk.modules() if isinstance(m, FeedForward)]
        if not targets:
            raise ValueError(f"{type(trunk).__name__} has no attention layers to put LoRA on")
        self.lora_layers = []
        self.routing_state = RoutingState()
        for module, names in targets:
            for name in names:
                layer = BatchedLoRALinear(getattr(module, name), n_experts=n_experts, rank=rank, alpha=alpha,
                                          init_b_std=init_b_std)
                layer.routing = self.routing_state
                setattr(module, name, layer)
                self.lora_layers.append(layer)

    def lora_parameters(self):
        for layer in self.lora_layers:
            yield layer.lora_a
            yield layer.lora_b

    @contextlib.contextmanager
    def routing(self, expert_index: torch.Tensor | None):
        """Sets every layer's routing; rows that all pick one expert take the single-expert path."""
        single = None
        if expert_index is not None and expert_index.numel() == 1:
            single = int(expert_index.reshape(()))
        elif expert_index is not None and expert_index.numel() > 0 and bool((expert_index == expert_index[0]).all()):
            single = int(expert_index[0])
        state = self.routing_state
        state.index, state.single, state.groups = expert_index, single, None
        try:
            yield
        finally:
            state.index, state.single = None, None

    @property
    def merged(self) -> bool:
        return all(layer.merged for layer in self.lora_layers)

    def merge(self) -> None:
        for layer in self.lora_layers:
            layer.merge()

    def unmerge(self) -> None:
        for layer in self.lora_layers:
            layer.unmerge()

    def forward(self, noisy_action: torch.Tensor, observation: torch.Tensor, timestep: torch.Tensor) -> torch.Tensor:
        k = self.n_experts
        expand = lambda x: x.unsqueeze(0).expand(k, *x.shape)  # noqa: E731
        with self.routing(None):
            out = self.trunk(expand(noisy_action), expand(observation), expand(timestep))
        return out.movedim(0, 1)

    def forward_routed(self, noisy_action: torch.Tensor, observation: torch.Tensor, timestep: torch.Tensor,
                       expert_index: torch.Tensor) -> torch.Tensor:
        b, top = expert_index.shape
        if not bool(((expert_index >= 0) & (expert_index < self.n_experts)).all()):
            raise ValueError(f"expert_index must be in [0, {self.n_experts}), got range "
                             f"[{int(expert_index.min())}, {int(expert_index.max())}]")
        if top == 1:
            rep = lambda x: x  # noqa: E731
        else:
            rep = lambda x: x.unsqueeze(1).expand(b, top, *x.shape[1:]).reshape(b * top, *x.shape[1:])  # noqa: E731
        out = self.trunk_routed(rep(noisy_action), rep(observation), rep(timestep), expert_index.reshape(-1))
        return out.reshape(b, top, *out.shape[1:])

    def trunk_routed(self, noisy_action: torch.Tensor, observation: torch.Tensor, timestep: torch.Tensor,
                     expert_index: torch.Tensor) -> torch.Tensor:
        """The trunk with row n on expert ``expert_index[n]`` ([N]). Merged, with several experts among the rows,
        the rows run sorted by expert, each layer one matmul per expert's slice (gathering a weight matrix per
        row cost 1.7x a teacher call at batch 64), and come back in their order."""
        index = expert_index.reshape(-1)
        if index.numel() <= 1 or not self.lora_layers[0].merged or bool((index == index[0]).all()):
            with self.routing(index):
                return self.trunk(noisy_action, observation, timestep)
        order = torch.argsort(index, stable=True)
        groups, start = [], 0
        for z, count in enumerate(torch.bincount(index, minlength=self.n_experts).tolist()):
            if count:
                groups.append((z, start, start + count))
                start += count
        state = self.routing_state
        state.index, state.single, state.groups = index[order], None, groups
        try:
            out = self.trunk(noisy_action[order], observation[order], timestep[order])
        finally:
            state.index, state.single, state.groups = None, None, None
        return torch.empty_like(out).index_copy_(0, order, out)
