"""Evaluate a checkpoint on its task: `python recipes/evaluate.py checkpoint=RUN_DIR/teacher.pt eval.nfe=16 eval.sampler=ddim`.

A `corde.pt` brings its own sampling (NFE 1, DDIM, fresh start 0.8); `eval.*` on the command line wins.
"""

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from corde_rl.builders import make_task, start_run
from corde_rl.config import EvalConfig
from corde_rl.evaluation.seeds import SAMPLING_KEYS, evaluate_over_seeds
from corde_rl.evaluation.pictures import save_rollout_artefacts
from corde_rl.utils.checkpoint import load_checkpoint
from corde_rl.utils.run_record import write_metrics


def checkpoint_sampling(eval_cfg, payload: dict) -> dict:
    """The eval config's sampling, where a checkpoint's own settings (a CoRDE policy's NFE, sampler,
    fresh start) fill every key not given on the command line."""
    own = payload.get("extra", {}).get("eval", {})
    given = {o.split("=", 1)[0].lstrip("+~") for o in HydraConfig.get().overrides.task}
    sampling = EvalConfig.from_mapping(eval_cfg).sampling()
    return sampling.merge({k: v for k, v in own.items() if k in SAMPLING_KEYS and f"eval.{k}" not in given}).to_dict()


@hydra.main(config_path="config", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir, device, _ = start_run(cfg, "evaluate")
    task = make_task(cfg)
    policy, payload = load_checkpoint(cfg.checkpoint, map_location=device, expect_task=task.name,
                                      expect_kind=("diffusion_policy", "corde", "vdd"))
    if getattr(policy, "obs_dim", task.obs_dim) != task.obs_dim:  # a checkpoint from before tasks were recorded
        raise ValueError(f"checkpoint {cfg.checkpoint} takes observations of size {policy.obs_dim}; task "
                         f"'{task.name}' gives {task.obs_dim}: set task= to the task it was trained on")
    if cfg.gate is not None:
        if payload["kind"] != "vdd" or cfg.gate not in policy.GATES:
            raise ValueError(f"gate={cfg.gate}: only a VDD checkpoint takes a gate, one of ('sample', 'argmax'); "
                             f"{cfg.checkpoint} is a '{payload['kind']}' checkpoint")
        policy.gate = str(cfg.gate)
    sampling = checkpoint_sampling(cfg.eval, payload)
    summary, per_seed, results = evaluate_over_seeds(policy, task, seeds=list(cfg.eval.seeds),
                                                     n_episodes=int(cfg.eval.n_episodes), device=device,
                                                     progress=bool(cfg.progress), workers=int(cfg.eval.workers),
                                                     backend=str(cfg.eval.backend),
                                                     **sampling)
    save_rollout_artefacts(task, results[0], run_dir=run_dir,
                           title=f"NFE {summary['nfe']} ({summary['sampler']}): success "
                           f"{per_seed[0]['success_rate']:.2f}", plot=bool(cfg.eval.plot))
    metrics = {"method": payload["kind"], "task": task.name, "checkpoint": str(cfg.checkpoint)} | summary | {
        "per_seed": per_seed}
    metrics = write_metrics(run_dir, metrics, task=task)
    print(f"NFE {summary['nfe']} ({summary['sampler']}): success {summary['success_rate']:.3f} ± "
          f"{summary['success_rate_std']:.3f}, task entropy {summary.get('task_entropy', float('nan')):.3f} ± "
          f"{summary.get('task_entropy_std', float('nan')):.3f}")
    for name, value in summary.get("success_rate_per_task", {}).items():
        print(f"  {name:26s}{value:.3f} ± {summary['success_rate_per_task_std'][name]:.3f}")
    return metrics


if __name__ == "__main__":
    main()
