"""Incremental experts on a multi-task suite: `python recipes/distill_incremental.py` (MT10; budget=smoke: minutes).

Demos -> teacher -> concept encoder (all cached, shared with distill_corde) -> CoRDE with
`incremental.base_experts` experts on the old tasks (`distill.tasks`) -> `incremental.new_experts`
grown for `incremental.new_tasks`, the old experts frozen -> the retrain-all reference (CoRDE with
K + K' experts on every task: distill_corde's model). All three evaluated on every task; metrics.json
holds old-task success before and after the growth (forgetting), new-task success against retraining
all, the parameters each route adds and its training time, and LIBERO's lifelong measures for these two
stages (old tasks, then new): forward transfer (each stage's tasks right after they are learnt) and
backward transfer (the old tasks' change after the new ones; negative is forgetting).

`incremental.new_tasks` takes task names or indices: `task=libero_object 'incremental.new_tasks=[7,8,9]'`.
"""

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from corde_rl.builders import Builder, growth_steps, make_task, start_run
from corde_rl.utils.checkpoint import copy_checkpoint
from corde_rl.utils.timing import training_record
from corde_rl.utils.run_record import write_metrics


def task_means(summary: dict, old: list[str], new: list[str]) -> dict:
    per = summary["success_rate_per_task"]
    return {"old_tasks_success": float(np.mean([per[t] for t in old])),
            "new_tasks_success": float(np.mean([per[t] for t in new])),
            "success_rate": summary["success_rate"], "success_rate_per_task": per,
            "per_seed_old_new": [{"seed": m["seed"],
                                  "old": float(np.mean([m["success_rate_per_task"][t] for t in old])),
                                  "new": float(np.mean([m["success_rate_per_task"][t] for t in new]))}
                                 for m in summary["_per_seed"]]}


def resolve_new_tasks(cfg: DictConfig) -> None:
    """``incremental.new_tasks`` entries that are indices (LIBERO's task names are sentences) become names."""
    entries = list(cfg.incremental.new_tasks)
    if not any(isinstance(e, int) or str(e).isdigit() for e in entries):
        return
    groups = list(make_task(cfg).groups or [])
    names = []
    for entry in entries:
        if isinstance(entry, int) or str(entry).isdigit():
            if not 0 <= int(entry) < len(groups):
                raise ValueError(f"incremental.new_tasks: index {entry} is not a task of '{cfg.task.name}' "
                                 f"(it has {len(groups)}: 0 to {len(groups) - 1})")
            entry = groups[int(entry)]
        names.append(str(entry))
    cfg.incremental.new_tasks = names


def lifelong_transfer(metrics: dict) -> dict:
    """LIBERO's forward and backward transfer (Liu et al., 2023) over two stages, old tasks then new, from the
    success at the end of each stage's training (LIBERO also averages over checkpoints within a stage)."""
    before, after_old = metrics["base"]["old_tasks_success"], metrics["incremental"]["old_tasks_success"]
    return {"fwt": (before + metrics["incremental"]["new_tasks_success"]) / 2, "bwt": after_old - before}


def number(value) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def lora_params(policy, experts: slice) -> int:
    return sum(p[experts].numel() for p in policy.experts.lora_parameters())


@hydra.main(config_path="config", config_name="distill_incremental", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    resolve_new_tasks(cfg)
    run_dir, device, logger = start_run(cfg, "distill_incremental")
    b = Builder(cfg, device=device, logger=logger)
    groups, inc = b.task.groups, cfg.incremental
    if groups is None:
        raise ValueError(f"distill_incremental needs a multi-task task (task=mt10); '{b.task.name}' has one task")
    new = [str(t) for t in inc.new_tasks]
    unknown = sorted(set(new) - set(groups))
    if unknown:
        raise ValueError(f"incremental.new_tasks names {unknown}, not tasks of '{b.task.name}': {list(groups)}")
    old = [t for t in groups if t not in new]
    if not old:
        raise ValueError("incremental.new_tasks names every task: no old tasks to distil the base model on")
    b.demos()
    teacher = b.teacher()
    encoder = b.concept_encoder()
    base_cfg = OmegaConf.merge(cfg.distill, {"n_experts": int(inc.base_experts), "tasks": old})
    base = b.corde(teacher, encoder, distill=base_cfg)
    routes = {"base": {"path": b.corde_path, "fingerprint": b.fingerprints["corde"], "policy": base}}
    art, grown = b.grown_corde(base, base_fingerprint=routes["base"]["fingerprint"], teacher=teacher, encoder=encoder,
                               old_tasks=old)
    routes["incremental"] = {"path": art.path / "corde.pt", "fingerprint": art.fingerprint, "policy": grown}
    if inc.retrain_all:
        full_cfg = OmegaConf.merge(cfg.distill, {"n_experts": int(inc.base_experts) + int(inc.new_experts)})
        full = b.corde(teacher, encoder, distill=full_cfg)
        routes["retrain_all"] = {"path": b.corde_path, "fingerprint": b.fingerprints["corde"], "policy": full}
    if not b.strategy.is_main:  # data parallel: the other ranks trained; rank 0 evaluates and reports
        return {}
    sampling = b.eval_sampling(b.corde_sampling())
    k = int(inc.base_experts)
    metrics = {"method": "incremental", "task": b.task.name, "seed": cfg.seed, "old_tasks": old, "new_tasks": new,
               "fingerprints": b.fingerprints | {f"corde_{name}": r["fingerprint"] for name, r in routes.items()}}
    for name, route in routes.items():
        copy_checkpoint(route["path"], run_dir / f"corde_{name}.pt", {"eval": b.corde_sampling()})
        summary, per_seed, _ = b.evaluate(route["policy"], sampling)
        record = training_record(route["path"].parent) or {}
        metrics[name] = task_means(summary | {"_per_seed": per_seed}, old, new) | {
            "success_rate_std": summary["success_rate_std"], "n_episodes": summary["n_episodes"],
            "n_experts": route["policy"].experts.n_experts, "train_seconds": record.get("seconds"),
            "train_steps": record.get("steps"), "train_threads": record.get("threads")}
    grown_params = lora_params(grown, slice(k, None)) + int(inc.new_experts) * (grown.router_net.net[-1].in_features + 1)
    metrics |= {"params_added": grown_params, "params_base_experts": lora_params(base, slice(None)),
                "forgetting": metrics["base"]["old_tasks_success"] - metrics["incremental"]["old_tasks_success"]}
    metrics["lifelong"] = lifelong_transfer(metrics)
    if "retrain_all" in routes:
        full_new = metrics["retrain_all"]["new_tasks_success"]
        metrics["new_over_retrain_all"] = metrics["incremental"]["new_tasks_success"] / full_new if full_new else None
        seconds = (metrics["incremental"]["train_seconds"], metrics["retrain_all"]["train_seconds"])
        metrics["time_over_retrain_all"] = seconds[0] / seconds[1] if None not in seconds else None
        metrics["steps_over_retrain_all"] = growth_steps(cfg) / int(cfg.distill.steps)
    metrics["success_rate"] = metrics["incremental"]["success_rate"]
    metrics = write_metrics(run_dir, metrics, b)
    print(f"{'route':14s}{'experts':>8s}{'old tasks':>11s}{'new tasks':>11s}{'all':>8s}{'train s':>9s}")
    for name in routes:
        m = metrics[name]
        print(f"{name:14s}{m['n_experts']:>8d}{m['old_tasks_success']:>11.3f}{m['new_tasks_success']:>11.3f}"
              f"{m['success_rate']:>8.3f}{m['train_seconds'] or float('nan'):>9.0f}")
    print(f"forgetting (old tasks, base - incremental) {metrics['forgetting']:+.3f}; parameters added {grown_params:,}"
          + (f"; new tasks vs retrain all {number(metrics['new_over_retrain_all'])}, training time "
             f"{number(metrics['time_over_retrain_all'])}x of it" if "retrain_all" in routes else ""))
    print(f"LIBERO's lifelong measures over the two stages: forward transfer {metrics['lifelong']['fwt']:.3f}, "
          f"backward transfer {metrics['lifelong']['bwt']:+.3f}")
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
