"""Which expert the router picks on the demonstrations' own steps, against the demonstrator's stage labels
(``meta/phase``: analysis only, never seen in training): NMI(active expert, stage) and the stages x experts
table. Where a task has no phase readable from its observation (LIBERO), this is its stage alignment."""
from pathlib import Path

import numpy as np
import torch

from corde_rl.data.dataset import episode_bounds
from corde_rl.metrics.concepts import normalized_mutual_information
from corde_rl.metrics.expert_usage import plot_usage_by_group, usage_by_group


def demo_windows(observation: torch.Tensor, episode: torch.Tensor, n_obs_steps: int) -> torch.Tensor:
    """[T, n, O]: at each step the last ``n_obs_steps`` observations of its episode, the first repeated before
    the episode's start (as the replay buffer's windows and the env's history at a reset)."""
    starts, ends = episode_bounds(episode.cpu().numpy())
    first = torch.as_tensor(np.repeat(starts, ends - starts), dtype=torch.long)  # each step's episode start
    index = torch.arange(len(episode))[:, None] + torch.arange(-(n_obs_steps - 1), 1)[None]
    index = torch.maximum(index, first[:, None])
    return observation[index]


def demo_stage_routing(route, dataset, *, n_obs_steps: int, n_experts: int, device="cpu", batch: int = 4096,
                       run_dir: Path | None = None, name: str = "CoRDE") -> dict | None:
    """``route(observation [B, n, O]) -> (index [B, k], weights)`` on every demonstration step: NMI of the top-1
    expert with the stage (with the (task, stage) pair on multi-task demos, where a stage index means a step of
    that task's plan), and each stage's share of steps per expert (a picture in ``run_dir``). None without labels."""
    meta = dataset.get("meta", None)
    if meta is None or "phase" not in meta.keys():
        return None
    phase = meta.get("phase").reshape(-1).long().cpu()
    windows = demo_windows(dataset.get("observation"), dataset.get("episode").reshape(-1), n_obs_steps)
    with torch.no_grad():
        experts = torch.cat([route(windows[i: i + batch].to(device))[0][:, 0].cpu()
                             for i in range(0, len(windows), batch)])
    report = {"stage_nmi": normalized_mutual_information(experts, phase), "steps": len(phase)}
    if "task" in meta.keys():
        task = meta.get("task").reshape(-1).long().cpu()
        report["task_stage_nmi"] = normalized_mutual_information(experts, task * (int(phase.max()) + 1) + phase)
    stages = torch.unique(phase).tolist()
    z, p = experts.numpy(), phase.numpy()
    per = usage_by_group([z[p == s] for s in stages], np.arange(len(stages)), n_groups=len(stages), n_experts=n_experts)
    report["experts_by_stage"] = {int(s): row.tolist() for s, row in zip(stages, per)}
    report["stage_share"] = share = {int(s): float((p == s).mean()) for s in stages}
    if run_dir is not None:
        plot_usage_by_group(per, [f"stage {s} ({share[s]:.0%})" for s in stages],
                            Path(run_dir) / "experts_by_demo_stage.png",
                            title=f"{name}: share of each demonstrator stage's steps per expert (demos)")
    return report
