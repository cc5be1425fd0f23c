"""One scaling measurement in its own process (``benchmark.py part=scale`` runs it, under torchrun for 2 ranks):

    python -m corde_rl.benchmark.scale_probe train --kind corde --steps 20 --batch 64 --experts 8
    python -m corde_rl.benchmark.scale_probe resume --kind teacher
    python -m corde_rl.benchmark.scale_probe eval --task mt10 --env '{"max_steps": 150}' --workers 2 --episodes 40

Models are the recipe's defaults (distill_corde's composed config and its default task: the teacher's trunk,
CoRDE's distill settings) on synthetic episodes of the task's shapes; throughput and memory do not depend on
the data.
Rank 0 prints one JSON line.
"""
from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from corde_rl.utils import distributed, seed_everything

CONFIG = Path(__file__).resolve().parents[2] / "recipes" / "config"


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def synthetic_episodes(obs_dim: int, action_dim: int, n: int = 64, length: int = 100) -> TensorDict:
    g = torch.Generator().manual_seed(0)
    obs = torch.cumsum(0.01 * torch.randn(n, length, obs_dim, generator=g), 1)
    action = 0.01 * torch.randn(n, length, action_dim, generator=g)
    return TensorDict({"observation": obs.reshape(-1, obs_dim), "action": action.reshape(-1, action_dim),
                       "episode": torch.arange(n).repeat_interleave(length), "step": torch.arange(length).repeat(n)},
                      [n * length])


def setup(kind: str, batch: int, experts: int):
    """(update closure factory, modules) for ``kind`` at the recipe's default settings."""
    from hydra import compose, initialize_config_dir

    from corde_rl.builders import Builder
    from corde_rl.concepts.autocgp import AutoCGPEncoder
    from corde_rl.data.replay import make_replay_buffer

    with initialize_config_dir(config_dir=str(CONFIG), version_base="1.3"):
        cfg = compose(config_name="distill_corde", overrides=[f"distill.n_experts={experts}", "progress=false"])
    b = Builder(cfg)
    data = synthetic_episodes(b.task.obs_dim, b.task.action_dim)
    world = distributed.current().world_size
    buffer = make_replay_buffer(data, n_obs_steps=int(cfg.data.n_obs_steps), horizon=int(cfg.data.horizon),
                                batch_size=batch // world)
    teacher = b.make_teacher()
    teacher.set_normalizers(data["observation"], data["action"])
    if kind == "teacher":
        return cfg, teacher, buffer, None
    encoder = AutoCGPEncoder(obs_dim=b.task.obs_dim, n_obs_steps=int(cfg.data.n_obs_steps),
                             n_concepts=int(cfg.concepts.n_concepts), d_model=int(cfg.concepts.d_model))
    encoder.set_normalizer(data["observation"])
    policy = b.corde_policy(teacher.eval(), encoder.eval().requires_grad_(False))
    return cfg, policy, buffer, b


class SavedActivations:
    """Bytes autograd saves for backward in a step (distinct storages), the largest over the steps: the
    activation memory of training, deterministic where the process's peak RSS depends on the allocator."""

    def __init__(self):
        self.step, self.peak = {}, 0

    def pack(self, tensor):
        storage = tensor.untyped_storage()
        self.step[storage.data_ptr()] = storage.nbytes()
        return tensor

    def __call__(self, *_):  # a training-loop hook: after each step
        self.peak = max(self.peak, sum(self.step.values()))
        self.step = {}


def train(kind: str, steps: int, *, batch: int, experts: int, checkpoint=None) -> dict:
    from corde_rl.modules.mapping_step import MappingUpdate
    from corde_rl.objectives.corde import CoRDELoss
    from corde_rl.training import train_corde, train_diffusion_policy

    cfg, model, buffer, b = setup(kind, batch, experts)
    baseline = peak_rss_mb()
    saved = SavedActivations()
    start = time.perf_counter()
    with torch.autograd.graph.saved_tensors_hooks(saved.pack, lambda t: t):
        if kind == "teacher":
            train_diffusion_policy(model, buffer, steps=steps, warmup=2, progress=False, checkpoint=checkpoint,
                                   log_every=10 ** 9, hooks=[saved])
        else:
            d = cfg.distill
            loss = CoRDELoss(float(d.data_weight), str(d.loss_weighting), model.teacher.schedule,
                             str(d.router_target))
            train_corde(b.corde_pipeline(model), loss, policy=model, buffer=buffer, steps=steps, progress=False,
                        hooks=[MappingUpdate(model.prior), saved], checkpoint=checkpoint, log_every=10 ** 9)
    seconds = time.perf_counter() - start
    return {"kind": kind, "steps": steps, "batch": batch, "experts": experts, "seconds": seconds,
            "samples_per_s": steps * batch / seconds, "world_size": distributed.current().world_size,
            "threads": torch.get_num_threads(), "baseline_rss_mb": baseline, "peak_rss_mb": peak_rss_mb(),
            "saved_activations_mb": saved.peak / 2 ** 20}


def resume_cost(kind: str, steps: int, *, batch: int, experts: int, scratch: Path) -> dict:
    """Training time per step without checkpoints, and with a checkpoint at every step (save cost), the
    checkpoint's size and the time to load it back (one resume)."""
    from corde_rl.training.loop import CheckpointSpec

    plain = train(kind, steps, batch=batch, experts=experts)
    path = scratch / f"{kind}_state.pt"
    saving = train(kind, steps, batch=batch, experts=experts, checkpoint=CheckpointSpec(path, every=1))
    start = time.perf_counter()
    torch.load(path, weights_only=False)
    load_s = time.perf_counter() - start
    per_step, per_save = plain["seconds"] / steps, (saving["seconds"] - plain["seconds"]) / max(steps - 1, 1)
    return {"kind": kind, "ms_per_step": 1000 * per_step, "ms_per_checkpoint": 1000 * per_save,
            "checkpoint_mb": path.stat().st_size / 2 ** 20, "ms_to_load": 1000 * load_s,
            "overhead_at_500": per_save / (500 * per_step)}


def eval_throughput(task_name: str, settings: dict, *, workers: int, n_episodes: int, nfe: int) -> dict:
    """Env steps per second of one evaluation seed in ``workers`` processes (an untrained default teacher: the
    policy's compute is that of a trained one), over the collection and over the whole call (start-up too)."""
    from hydra import compose, initialize_config_dir

    from corde_rl.builders import Builder
    from corde_rl.evaluation.seeds import evaluate_policy

    overrides = ([f"task={task_name}"] if task_name else []) + [f"env.{k}={json.dumps(v).replace(' ', '')}"
                                                               for k, v in settings.items()]
    with initialize_config_dir(config_dir=str(CONFIG), version_base="1.3"):
        cfg = compose(config_name="distill_corde", overrides=overrides)
    b = Builder(cfg)
    teacher = b.make_teacher()
    teacher.set_normalizers(torch.zeros(2, b.task.obs_dim), torch.ones(2, b.task.action_dim) * 0.01)
    start = time.perf_counter()
    result = evaluate_policy(teacher.eval(), b.task, n_episodes=n_episodes, seed=0, workers=workers, nfe=nfe,
                             sampler="ddim")
    wall = time.perf_counter() - start
    steps = int(result.lengths.sum())
    return {"task": b.task.name, "workers": workers, "n_episodes": n_episodes, "env_steps": steps,
            "collect_seconds": result.seconds, "wall_seconds": wall, "steps_per_s": steps / result.seconds,
            "steps_per_s_with_start": steps / wall}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("what", choices=("train", "resume", "eval"))
    p.add_argument("--task", default=None, help="a registered task (default: the recipe's)")
    p.add_argument("--env", default="{}")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--episodes", type=int, default=64)
    p.add_argument("--nfe", type=int, default=1)
    p.add_argument("--kind", choices=("teacher", "corde"), default="teacher")
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--experts", type=int, default=8)
    p.add_argument("--scratch", default="/tmp")
    a = p.parse_args()
    strategy = distributed.init_distributed("cpu")
    seed_everything(0)
    if a.what == "train":
        out = train(a.kind, a.steps, batch=a.batch, experts=a.experts)
    elif a.what == "eval":
        out = eval_throughput(a.task, json.loads(a.env), workers=a.workers, n_episodes=a.episodes, nfe=a.nfe)
    else:
        out = resume_cost(a.kind, a.steps, batch=a.batch, experts=a.experts, scratch=Path(a.scratch))
    if strategy.is_main:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
