"""Data parallelism for the training loop (corde_rl.training.loop): the process group, gradient averaging and batch shards.

Under ``torchrun`` (``WORLD_SIZE`` > 1) every rank holds a replica of the trained modules and the same
RNG state. Each step draws the *global* batch's random numbers (window anchors, timesteps, noise) on
every rank and keeps only its own contiguous shard of rows (``shard_rows``), so that the union of the
shards is exactly the batch one process would draw; gradients are averaged over ranks after
``backward`` (what ``DistributedDataParallel``'s reducer does; done explicitly because CoRDE's trained
parameters are used across several pipeline modules and VDD alternates two optimisers), so every
rank takes the same optimiser step. Sums that the maths defines over the whole batch (P_CE's soft
counts) are all-reduced by their owners (``corde_rl.corde.mapping.all_reduce_counts``).

``replicated()`` turns the sharding off for a block: every rank then draws and trains on the whole
batch (the concept encoders, whose codebook EMA and usage terms are batch statistics).
"""
from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class Strategy:
    rank: int = 0
    world_size: int = 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    def barrier(self) -> None:
        if self.distributed:
            dist.barrier()

    def average_gradients(self, params) -> None:
        """grad <- mean over ranks (one flat all-reduce)."""
        if not self.distributed:
            return
        grads = [p.grad for p in params if p.grad is not None]
        if not grads:
            return
        flat = torch.cat([g.reshape(-1) for g in grads])
        dist.all_reduce(flat, op=dist.ReduceOp.SUM)
        flat /= self.world_size
        offset = 0
        for g in grads:
            g.copy_(flat[offset:offset + g.numel()].view_as(g))
            offset += g.numel()

    def broadcast_object(self, obj):
        """rank 0's ``obj`` on every rank."""
        if not self.distributed:
            return obj
        box = [obj]
        dist.broadcast_object_list(box, src=0)
        return box[0]


_SINGLE = Strategy()
_active: Strategy = _SINGLE
_sharding = True


def current() -> Strategy:
    return _active


def init_distributed(device: torch.device | str = "cpu") -> Strategy:
    """The process group from torchrun's environment (gloo on CPU, nccl on CUDA); one process: a no-op."""
    global _active
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        _active = _SINGLE
        return _active
    if not dist.is_initialized():
        backend = "nccl" if torch.device(device).type == "cuda" else "gloo"
        dist.init_process_group(backend=backend)
    _active = Strategy(rank=dist.get_rank(), world_size=dist.get_world_size())
    return _active


@contextlib.contextmanager
def replicated():
    """Within the block every rank draws the whole batch (no shards)."""
    global _sharding
    before, _sharding = _sharding, False
    try:
        yield
    finally:
        _sharding = before


def shard_layout() -> tuple[int, int]:
    """(rank, world size) that batch draws shard over now: (0, 1) without sharding."""
    s = _active
    return (s.rank, s.world_size) if (_sharding and s.distributed) else (0, 1)


def shard_rows(draw, n: int):
    """``draw(n_global)`` -> this rank's ``n`` rows of the global draw (n_global = n * world size)."""
    rank, world = shard_layout()
    if world == 1:
        return draw(n)
    return draw(n * world)[rank * n:(rank + 1) * n]


def randn_rows(shape, *, device=None, dtype=None) -> torch.Tensor:
    """``torch.randn(shape)``, this rank's rows (dim 0) of the global batch's noise."""
    shape = tuple(shape)
    return shard_rows(lambda n: torch.randn((n, *shape[1:]), dtype=dtype, device=device), shape[0])


def randn_rows_like(like: torch.Tensor) -> torch.Tensor:
    return randn_rows(like.shape, device=like.device, dtype=like.dtype)


def randint_rows(low: int, high: int, *, n: int, device=None, generator=None) -> torch.Tensor:
    return shard_rows(lambda m: torch.randint(low, high, (m,), device=device, generator=generator), n)


def rand_rows(n: int, device=None) -> torch.Tensor:
    return shard_rows(lambda m: torch.rand((m,), device=device), n)
