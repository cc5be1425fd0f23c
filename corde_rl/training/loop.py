"""The one training loop: the teacher, the concept encoders, CoRDE and VDD all run through it.

    loop = TrainingLoop("teacher", steps=..., modules={"policy": policy},
                        optimizers={"main": OptimSpec(policy.parameters(), lr=1e-3, schedule="warmup_cosine")},
                        ema={"policy": (policy, 0.999)}, checkpoint=CheckpointSpec(path, every=500, resume=True))
    def update(step):                        # an objective's step: sample, loss, ``loop.step(name, loss)``
        loss = loss_module(buffer.sample())
        loop.step("main", loss["loss_diffusion"])
        return loss.detach()                 # scalars, logged every ``log_every`` steps
    loop.run(update)

The loop owns the optimisers and schedulers (built from ``OptimSpec``), the EMA copies, gradient
averaging across data-parallel ranks (``corde_rl.utils.distributed``), gradient clipping, the
progress bar, logging, non-finite checks (a NaN loss or weight stops the run, naming the step), and
periodic atomic checkpoints that hold everything a bit-identical resume needs: the modules' state
(P_CE is a buffer of the CoRDE policy), optimisers, schedulers, EMA, every RNG state (torch, CUDA,
numpy, python and the generators it is given), the hooks' state, the step and the resolved config.
"""
from __future__ import annotations

import math
import random
from collections.abc import Callable, Iterable, Mapping
from dataclasses import KW_ONLY, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from corde_rl.utils import distributed
from corde_rl.utils.checkpoint import atomic_save, read_payload
from corde_rl.utils.ema import EMA
from corde_rl.utils.logging import log_metrics

CHECKPOINT_FORMAT = 1
SCHEDULES = ("constant", "cosine", "warmup_cosine")


class NonFiniteError(RuntimeError):
    """A loss or a weight became NaN or infinite: the run stops and nothing of it is cached."""


class ResumeError(RuntimeError):
    """A training checkpoint that cannot be resumed (damaged, another run's, another format)."""


@dataclass
class OptimSpec:
    """One optimiser: its parameters (or param groups), Adam or AdamW, a learning-rate schedule."""

    params: Iterable
    _: KW_ONLY
    lr: float = 1e-3
    kind: str = "adam"
    weight_decay: float = 0.0
    schedule: str = "constant"
    warmup: int = 0
    grad_clip: float | None = None

    def build(self, steps: int):
        if self.kind not in ("adam", "adamw"):
            raise ValueError(f"optimiser kind must be adam or adamw, got '{self.kind}'")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got '{self.schedule}'")
        params = list(self.params)
        opt_cls = torch.optim.AdamW if self.kind == "adamw" else torch.optim.Adam
        opt = opt_cls(params, lr=self.lr, weight_decay=self.weight_decay)
        if self.schedule == "constant":
            sched = None
        elif self.schedule == "cosine":
            sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, max(steps, 1))
        else:
            sched = cosine_with_warmup(opt, self.warmup, steps)
        return opt, sched


def cosine_with_warmup(optimizer, warmup: int, total: int):
    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        return 0.5 * (1 + math.cos(math.pi * min(1.0, (step - warmup) / max(1, total - warmup))))
    return torch.optim.lr_scheduler.LambdaLR(optimizer, factor)


@dataclass
class CheckpointSpec:
    """Where the loop's training state goes, how often (``every`` steps; 0: never) and whether to resume."""

    path: Path | str
    every: int = 0
    resume: bool = False
    config: dict = field(default_factory=dict)  # the resolved config; a resume must match it

    @property
    def previous(self) -> Path:
        path = Path(self.path)
        return path.with_name(path.stem + ".prev" + path.suffix)


def rng_state(generators: Mapping[str, torch.Generator]) -> dict:
    state = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate(),
             "generators": {k: g.get_state() for k, g in generators.items()}}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict, generators: Mapping[str, torch.Generator]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    for k, g in generators.items():
        g.set_state(state["generators"][k])


def all_finite(modules: Iterable[torch.nn.Module]) -> str | None:
    """The name of the first non-finite parameter or floating buffer, or None."""
    for owner in modules:
        for name, t in list(owner.named_parameters()) + list(owner.named_buffers()):
            if t.is_floating_point() and not bool(torch.isfinite(t).all()):
                return name
    return None


class TrainingLoop:
    def __init__(self, name: str, *, steps: int, modules: Mapping[str, torch.nn.Module],
                 optimizers: Mapping[str, OptimSpec], ema: Mapping[str, tuple[torch.nn.Module, float]] | None = None,
                 hooks: Iterable[Callable] = (), generators: Mapping[str, torch.Generator] | None = None,
                 logger=None, log_every: int = 100, checkpoint: CheckpointSpec | None = None, progress: bool = True):
        if steps < 1:
            raise ValueError(f"steps must be >= 1, got {steps}")
        if log_every < 1:
            raise ValueError(f"log_every must be >= 1, got {log_every}")
        self.name, self.steps, self.modules = name, int(steps), dict(modules)
        self.specs = dict(optimizers)
        built = {k: spec.build(self.steps) for k, spec in self.specs.items()}
        self.optimizers = {k: o for k, (o, _) in built.items()}
        self.schedulers = {k: s for k, (_, s) in built.items() if s is not None}
        self.ema = {k: EMA(m, decay) for k, (m, decay) in (ema or {}).items()}
        self._ema_sources = {k: m for k, (m, _) in (ema or {}).items()}
        self.hooks, self.generators = list(hooks), dict(generators or {})
        self.logger, self.log_every, self.checkpoint, self.progress = logger, int(log_every), checkpoint, progress
        self.strategy = distributed.current()
        self.step_index = 0
        self.start_step = 0  # > 0 after a resume

    # what an objective's update calls
    def is_log_step(self, step: int) -> bool:
        return step % self.log_every == 0 or step == self.steps - 1

    def step(self, name: str, loss: torch.Tensor) -> torch.Tensor | None:
        """zero_grad, backward, gradients averaged over ranks, clipped, one optimiser step; returns the
        gradient norm before clipping when the spec clips."""
        opt, spec = self.optimizers[name], self.specs[name]
        if not bool(torch.isfinite(loss.detach())):
            raise NonFiniteError(f"{self.name}: the '{name}' loss is {float(loss.detach()):g} at step {self.step_index}; "
                                 "training stopped, nothing was cached (lower the learning rate or check the data)")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        params = [p for group in opt.param_groups for p in group["params"]]
        if distributed.shard_layout()[1] > 1:  # replicated blocks train on the same batch everywhere
            self.strategy.average_gradients(params)
        norm = None
        if spec.grad_clip is not None:
            norm = torch.nn.utils.clip_grad_norm_(params, spec.grad_clip)
        opt.step()
        return norm

    def lr(self, name: str) -> float:
        return self.optimizers[name].param_groups[0]["lr"]

    # the run
    def run(self, update: Callable[[int], Mapping | tuple]) -> dict:
        """Runs ``update(step)`` for the remaining steps; returns the last logged scalars.

        ``update`` returns its scalars, or (scalars, batch): the hooks then get ``hook(batch, step)``
        (CoRDE's P_CE M-step reads the E-step's batch), else ``hook(scalars, step)``."""
        if self.checkpoint is not None and self.checkpoint.resume:
            self._resume()
        logged: dict = {}
        bar = tqdm(range(self.start_step, self.steps), desc=self.name, initial=self.start_step, total=self.steps,
                   disable=not (self.progress and self.strategy.is_main), mininterval=2.0)
        for step in bar:
            self.step_index = step
            out = update(step) or {}
            out, batch = out if isinstance(out, tuple) else (out, out)
            for sched in self.schedulers.values():
                sched.step()
            for k, e in self.ema.items():
                e.update(self._ema_sources[k])
            for hook in self.hooks:
                hook(batch, step)
            if self.is_log_step(step):
                logged = {k: float(v) for k, v in out.items() if _scalar(v)}
                bad = [k for k, v in logged.items() if not math.isfinite(v)]
                if bad:
                    raise NonFiniteError(f"{self.name}: {bad} not finite at step {step}; training stopped, "
                                         "nothing was cached")
                logged |= {f"lr_{k}": self.lr(k) for k in self.optimizers}
                bar.set_postfix({k: f"{v:.4g}" for k, v in list(logged.items())[:3]})
                if self.logger is not None and self.strategy.is_main:
                    log_metrics(self.logger, {f"{self.name}/{k}": v for k, v in logged.items()}, step)
            if self.checkpoint is not None and self.checkpoint.every and (step + 1) % self.checkpoint.every == 0 \
                    and step + 1 < self.steps:
                self.save(step + 1)
        bad = all_finite(list(self.modules.values()) + [e.model for e in self.ema.values()])
        if bad is not None:
            raise NonFiniteError(f"{self.name}: weight '{bad}' is not finite after {self.steps} steps; "
                                 "nothing was cached")
        return logged

    # checkpoints
    def state(self, next_step: int) -> dict:
        return {"format": CHECKPOINT_FORMAT, "name": self.name, "step": next_step, "steps": self.steps,
                "world_size": self.strategy.world_size,
                "modules": {k: m.state_dict() for k, m in self.modules.items()},
                "optimizers": {k: o.state_dict() for k, o in self.optimizers.items()},
                "schedulers": {k: s.state_dict() for k, s in self.schedulers.items()},
                "ema": {k: e.state_dict() for k, e in self.ema.items()},
                "hooks": [h.state_dict() if hasattr(h, "state_dict") else None for h in self.hooks],
                "rng": rng_state(self.generators), "config": self.checkpoint.config if self.checkpoint else {}}

    def save(self, next_step: int) -> None:
        """The training state after ``next_step`` steps, written atomically; the one before it kept as
        ``<name>.prev.pt`` (rank 0 writes, the other ranks wait)."""
        if self.strategy.is_main:
            path = Path(self.checkpoint.path)
            state = self.state(next_step)
            if path.exists():
                path.replace(self.checkpoint.previous)
            atomic_save(state, path)
        self.strategy.barrier()

    def _resume(self) -> None:
        path = Path(self.checkpoint.path)
        if not path.exists():
            return
        state = read_payload(path, what=f"{self.name} training checkpoint", hint=self._damaged_hint(path))
        problems = []
        if state.get("format") != CHECKPOINT_FORMAT:
            problems.append(f"format {state.get('format')} (this code writes {CHECKPOINT_FORMAT})")
        if state.get("name") != self.name:
            problems.append(f"it trains '{state.get('name')}', not '{self.name}'")
        if state.get("steps") != self.steps:
            problems.append(f"it runs {state.get('steps')} steps, this run {self.steps}")
        if state.get("config") != self.checkpoint.config:
            problems.append("its config differs from this run's")
        if state.get("world_size") != self.strategy.world_size:
            problems.append(f"world size {state.get('world_size')}, this run {self.strategy.world_size}")
        if problems:
            raise ResumeError(f"cannot resume from {path}: " + "; ".join(problems)
                              + ". Run with resume=false to start over (the file is kept until then)")
        for k, m in self.modules.items():
            m.load_state_dict(state["modules"][k])
        for k, o in self.optimizers.items():
            o.load_state_dict(state["optimizers"][k])
        for k, s in self.schedulers.items():
            s.load_state_dict(state["schedulers"][k])
        for k, e in self.ema.items():
            e.load_state_dict(state["ema"][k])
        for h, hs in zip(self.hooks, state["hooks"]):
            if hs is not None:
                h.load_state_dict(hs)
        set_rng_state(state["rng"], self.generators)
        self.start_step = int(state["step"])
        if self.strategy.is_main:
            tqdm.write(f"{self.name}: resumed from {path} at step {self.start_step} of {self.steps}")

    def _damaged_hint(self, path: Path) -> str:
        prev = self.checkpoint.previous
        if prev.exists():
            return f"the checkpoint before it, {prev}, is intact: delete {path} to resume from it"
        return "run with resume=false to start over"


def _scalar(v) -> bool:
    return isinstance(v, (int, float)) or (isinstance(v, torch.Tensor) and v.numel() == 1)
