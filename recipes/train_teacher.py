"""Train the diffusion-policy teacher on a task's demonstrations and evaluate it.

    python recipes/train_teacher.py                      # Avoiding: demos, training, 3 x 480 rollouts
    python recipes/train_teacher.py task=reach budget=smoke
    python recipes/train_teacher.py logger=wandb hydra.run.dir=outputs/my_run
"""

import hydra
from omegaconf import DictConfig, OmegaConf

from corde_rl.builders import Builder, start_run
from corde_rl.evaluation.pictures import save_rollout_artefacts
from corde_rl.utils.checkpoint import save_checkpoint
from corde_rl.utils.logging import log_metrics
from corde_rl.utils.run_record import write_metrics


@hydra.main(config_path="config", config_name="train_teacher", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir, device, logger = start_run(cfg, "train_teacher")
    b = Builder(cfg, device=device, logger=logger)
    b.demos()
    teacher = b.teacher()
    if not b.strategy.is_main:  # data parallel: the other ranks trained; rank 0 evaluates and reports
        return {}
    print(f"teacher: {b.teacher_path}")
    save_checkpoint(run_dir / "teacher.pt", teacher, kind="diffusion_policy",
                    config=OmegaConf.to_container(cfg, resolve=True))

    summary, per_seed, results = b.evaluate(teacher)
    first = per_seed[0]
    save_rollout_artefacts(b.task, results[0], run_dir=run_dir,
                           title=f"teacher, NFE {summary['nfe']}: success "
                           f"{first['success_rate']:.2f}, entropy {first.get('task_entropy', float('nan')):.2f}",
                           plot=b.config.eval.plot)
    metrics = {"method": "teacher", "task": b.task.name, "seed": cfg.seed} | summary | {
        f"demo_{k}" if not k.startswith("demo_") else k: v for k, v in b.demo_stats.items() if k != "path"
    } | {"params_trunk": sum(p.numel() for p in teacher.parameters()), "fingerprints": b.fingerprints,
         "per_seed": per_seed}
    metrics = write_metrics(run_dir, metrics, b)
    log_metrics(logger, {f"eval/{k}": summary[k] for k in summary if k.endswith(("_rate", "_entropy", "_std"))},
                b.config.optim.steps)
    print(f"teacher NFE {summary['nfe']} ({summary['sampler']}): success {summary['success_rate']:.3f} "
          f"± {summary['success_rate_std']:.3f}, task entropy {summary.get('task_entropy', float('nan')):.3f} "
          f"± {summary.get('task_entropy_std', float('nan')):.3f} over {len(per_seed)} x {summary['n_episodes']} rollouts")
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
