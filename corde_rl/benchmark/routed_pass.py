"""The cost of one routed CoRDE trunk pass with merged experts against one teacher call, in one process:

    OMP_NUM_THREADS=1 python -m corde_rl.benchmark.routed_pass --batch 1 64 --experts 8

The trunk is the recipe's default (distill_corde's composed config and task), its LoRA experts random (B drawn
with std 0.02) and merged, each row routed to an expert drawn uniformly (a trained router spreads a batch over
fewer experts: this is the many-groups case). Two ways to run rows on several experts: ``gathered`` (a merged
weight matrix gathered per row, the path before the rows were sorted) and ``sorted`` (``LoRAExperts.trunk_routed``:
rows sorted by expert, one matmul per expert's slice). Timings interleave the three, best of ``--repeats`` rounds.
Prints one JSON line per batch size.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

CONFIG = Path(__file__).resolve().parents[2] / "recipes" / "config"


def best_ms(fns, *, calls: int, repeats: int) -> list[float]:
    """Each function's best mean time per call (ms) over ``repeats`` rounds, the functions interleaved in each."""
    best = [float("inf")] * len(fns)
    for _ in range(repeats):
        best = [min(b, _once(f, calls)) for b, f in zip(best, fns)]
    return best


def _once(f, calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        f()
    return (time.perf_counter() - start) / calls * 1e3


def main() -> None:
    from hydra import compose, initialize_config_dir

    from corde_rl.builders import Builder
    from corde_rl.nets.lora_experts import LoRAExperts

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 64])
    parser.add_argument("--experts", type=int, default=8)
    parser.add_argument("--calls", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    with initialize_config_dir(config_dir=str(CONFIG), version_base="1.3"):
        cfg = compose(config_name="distill_corde", overrides=["progress=false"])
    builder = Builder(cfg)
    trunk = builder.make_teacher().denoiser.eval()
    d = cfg.distill
    experts = LoRAExperts(trunk, n_experts=args.experts, rank=int(d.rank), alpha=float(d.alpha),
                          lora_mlp=bool(d.lora_mlp), init_b_std=0.02).eval()
    experts.merge()
    horizon, n_obs = int(cfg.data.horizon), int(cfg.data.n_obs_steps)
    g = torch.Generator().manual_seed(0)
    for batch in args.batch:
        x = torch.randn(batch, horizon, builder.task.action_dim, generator=g)
        obs = torch.randn(batch, n_obs, builder.task.obs_dim, generator=g)
        t = torch.randint(0, 100, (batch,), generator=g)
        index = torch.randint(0, args.experts, (batch,), generator=g)

        def gathered():
            with experts.routing(index):
                return experts.trunk(x, obs, t)

        with torch.no_grad():
            assert torch.allclose(gathered(), experts.trunk_routed(x, obs, t, index), atol=1e-5)
            teacher_ms, gathered_ms, sorted_ms = best_ms(
                [lambda: trunk(x, obs, t), gathered, lambda: experts.trunk_routed(x, obs, t, index)],
                calls=args.calls, repeats=args.repeats)
        print(json.dumps({"batch": batch, "experts": args.experts, "experts_in_batch": int(index.unique().numel()),
                          "teacher_call_ms": round(teacher_ms, 4), "gathered_ms": round(gathered_ms, 4),
                          "sorted_ms": round(sorted_ms, 4), "gathered_over_teacher": round(gathered_ms / teacher_ms, 3),
                          "sorted_over_teacher": round(sorted_ms / teacher_ms, 3),
                          "threads": torch.get_num_threads()}), flush=True)


if __name__ == "__main__":
    main()
