"""Evaluate a checkpoint: `python recipes/evaluate.py checkpoint=RUN_DIR/teacher.pt eval.nfe=16 eval.sampler=ddim`.

A `corde.pt` brings its own sampling (NFE 1, DDIM, fresh start 0.8); `eval.*` on the command line wins.
"""
import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from corde_rl.builders import evaluate_over_seeds, resolve_device
from corde_rl.metrics.plots import plot_rollouts
from corde_rl.utils.checkpoint import load_checkpoint


def with_checkpoint_sampling(eval_cfg, payload: dict):
    """A checkpoint's own sampling settings (a CoRDE policy's NFE, sampler, fresh start) fill the
    eval config, except keys given on the command line."""
    own = payload.get("extra", {}).get("eval", {})
    given = {o.split("=", 1)[0].lstrip("+~") for o in HydraConfig.get().overrides.task}
    return OmegaConf.merge(eval_cfg, {k: v for k, v in own.items() if f"eval.{k}" not in given})


@hydra.main(config_path="config", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    device = resolve_device(cfg.device)
    policy, payload = load_checkpoint(cfg.checkpoint, map_location=device)
    eval_cfg = with_checkpoint_sampling(cfg.eval, payload)
    summary, per_seed, results = evaluate_over_seeds(policy, eval_cfg, device)
    if cfg.eval.plot:
        plot_rollouts(results[0].paths, results[0].success, results[0].modes, run_dir / "rollouts.png",
                      f"NFE {summary['nfe']} ({summary['sampler']}): success {per_seed[0]['success_rate']:.2f}")
    metrics = {"method": payload["kind"], "task": "avoiding", "checkpoint": str(cfg.checkpoint)} | summary | {
        "per_seed": per_seed}
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(f"NFE {summary['nfe']} ({summary['sampler']}): success {summary['success_rate']:.3f} ± "
          f"{summary['success_rate_std']:.3f}, task entropy {summary['task_entropy']:.3f} ± "
          f"{summary['task_entropy_std']:.3f}")
    return metrics


if __name__ == "__main__":
    main()
