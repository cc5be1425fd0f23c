"""Which expert drove each step of the rollouts: usage, pictures, alignment with stages and tasks."""
from pathlib import Path

import numpy as np

from corde_rl.evaluation.pictures import rollout_paths
from corde_rl.metrics.expert_usage import (plot_usage_along_progress, plot_usage_by_group, rollout_experts,
                                           stage_alignment, usage_by_group)
from corde_rl.metrics.plots import plot_labels_on_paths


def rollout_report(route, n_experts: int, *, task, result, run_dir: Path, device, name: str = "CoRDE") -> dict:
    """``route(observation) -> (expert index [B, k], weights)`` (e.g. ``CoRDEPolicy.route``) at every replan
    of ``result``'s rollouts: usage, PPL, NMI with the task's stages and (multi-task) with the task."""
    experts = rollout_experts(route, result, device)
    steps = np.concatenate(experts)
    states = [result.states(i)[: len(e)] for i, e in enumerate(experts)]
    paths = rollout_paths(task, result)
    if paths is not None:
        plot_labels_on_paths(task, np.concatenate([p[: len(e)] for e, p in zip(experts, paths)]), labels=steps,
                             n_labels=n_experts, path=run_dir / "rollouts_by_expert.png",
                             title=f"{name} rollouts, coloured by the active expert", legend="expert")
    plot_usage_along_progress(experts, [task.progress(s) for s in states], n_experts=n_experts,
                              path=run_dir / "expert_usage.png", label=task.progress_label)
    usage = np.bincount(steps, minlength=n_experts) / len(steps)
    report = {"usage": usage.tolist(), "usage_min": float(usage.min()),
              "ppl": float(np.exp(-(usage * np.log(np.maximum(usage, 1e-12))).sum()))}
    if task.phase(states[0]) is not None:
        report["stage_nmi"] = stage_alignment(experts, [task.phase(s) for s in states])
    if task.groups is not None and result.groups is not None:  # multi-task: which experts serve which task
        per = usage_by_group(experts, result.groups, n_groups=len(task.groups), n_experts=n_experts)
        plot_usage_by_group(per, task.groups, run_dir / "experts_by_task.png")
        report["usage_per_task"] = {name: row.tolist() for name, row in zip(task.groups, per)}
        report["task_nmi"] = stage_alignment(experts, [np.full(len(e), g) for e, g in zip(experts, result.groups)])
    return report
