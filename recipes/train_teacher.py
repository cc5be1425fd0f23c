"""Train the diffusion-policy teacher on Avoiding and evaluate it.

    python recipes/train_teacher.py                      # full run (demos, training, 3 x 480 rollouts)
    python recipes/train_teacher.py budget=smoke         # under a minute
    python recipes/train_teacher.py logger=wandb hydra.run.dir=outputs/my_run
"""
import json

import hydra
from omegaconf import DictConfig, OmegaConf

from corde_rl.builders import evaluate_over_seeds, get_demos, get_teacher, start_run
from corde_rl.metrics.plots import plot_rollouts
from corde_rl.metrics.rollouts import save_rollouts
from corde_rl.utils.checkpoint import save_checkpoint
from corde_rl.utils.logging import log_metrics


@hydra.main(config_path="config", config_name="train_teacher", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir, device, logger = start_run(cfg, "train_teacher")

    dataset, demo_stats = get_demos(cfg.data, cfg.cache_dir, cfg.progress)
    teacher, cached_at, trained = get_teacher(cfg, dataset, cfg.cache_dir, device, logger, cfg.progress, cfg.retrain)
    print(f"teacher {'trained' if trained else 'reused'}: {cached_at}")
    save_checkpoint(run_dir / "teacher.pt", teacher, "diffusion_policy", OmegaConf.to_container(cfg, resolve=True))

    summary, per_seed, results = evaluate_over_seeds(teacher, cfg.eval, device)
    save_rollouts(results[0], run_dir / "rollouts.npz")
    if cfg.eval.plot:
        first = results[0]
        plot_rollouts(first.paths, first.success, first.modes, run_dir / "rollouts.png",
                      f"teacher, NFE {summary['nfe']}: success {per_seed[0]['success_rate']:.2f}, "
                      f"entropy {per_seed[0]['task_entropy']:.2f}")
    metrics = {"method": "teacher", "task": cfg.env.name, "seed": cfg.seed} | summary | {
        f"demo_{k}" if not k.startswith("demo_") else k: v for k, v in demo_stats.items() if k != "path"
    } | {"params_trunk": sum(p.numel() for p in teacher.parameters()), "per_seed": per_seed}
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    log_metrics(logger, {f"eval/{k}": v for k, v in summary.items()}, int(cfg.optim.steps))
    print(f"teacher NFE {summary['nfe']} ({summary['sampler']}): success {summary['success_rate']:.3f} "
          f"± {summary['success_rate_std']:.3f}, task entropy {summary['task_entropy']:.3f} "
          f"± {summary['task_entropy_std']:.3f} over {len(per_seed)} x {summary['n_episodes']} rollouts")
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
