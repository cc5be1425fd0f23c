"""Benchmarks. `python recipes/benchmark.py part=latency checkpoint=RUN_DIR/teacher.pt`

Times one action chunk (sampling from noise to a clean chunk) at each NFE and batch size
in one process, the median over repeats, and evaluates success and entropy at each NFE.
"""
import json
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from corde_envs.avoiding import AvoidingTask
from corde_rl.builders import evaluate_over_seeds, make_teacher, resolve_device
from corde_rl.utils.checkpoint import load_checkpoint
from corde_rl.utils.timing import median_ms

PARTS = ("latency",)


def latency_part(cfg: DictConfig, device) -> dict:
    if cfg.checkpoint:
        policy, _ = load_checkpoint(cfg.checkpoint, map_location=device)
    else:
        policy = make_teacher(cfg, AvoidingTask.obs_dim, AvoidingTask.action_dim).to(device)
    policy.eval()
    metrics = {"part": "latency", "device": str(device), "threads": torch.get_num_threads(),
               "checkpoint": cfg.checkpoint}
    rows = []
    for nfe in cfg.latency.nfes:
        row = {"nfe": int(nfe)}
        for batch in cfg.latency.batch_sizes:
            obs = torch.randn(int(batch), policy.n_obs_steps, policy.obs_dim, device=device)
            ms = median_ms(lambda: policy.sample_chunk(obs, nfe=int(nfe), sampler=cfg.eval.sampler),
                           cfg.latency.repeats, cfg.latency.warmup, device)
            metrics[f"latency_ms_teacher_nfe{nfe}_b{batch}"] = ms
            row[f"b{batch}"] = ms
        if cfg.checkpoint and cfg.latency.quality:
            summary, _, _ = evaluate_over_seeds(policy, cfg.eval, device, nfe=int(nfe))
            for key in ("success_rate", "success_rate_std", "task_entropy", "task_entropy_std"):
                metrics[f"teacher_nfe{nfe}_{key}"] = row[key] = summary[key]
        rows.append(row)
    metrics["latency_ms_teacher_nfe1"] = metrics.get(f"latency_ms_teacher_nfe1_b{cfg.latency.batch_sizes[0]}")
    print(f"teacher latency per action chunk (ms, median of {cfg.latency.repeats}; {device}, "
          f"{metrics['threads']} threads):")
    for row in rows:
        print("  " + "  ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()))
    return metrics


@hydra.main(config_path="config", config_name="benchmark", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    if cfg.part not in PARTS:
        raise ValueError(f"part must be one of {PARTS}, got '{cfg.part}'")
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    metrics = latency_part(cfg, resolve_device(cfg.device))
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
