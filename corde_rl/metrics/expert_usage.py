"""Which expert drove each step of a rollout, and how that lines up with the task's stages."""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from corde_rl.metrics.concepts import normalized_mutual_information  # noqa: E402
from corde_rl.metrics.plots import label_colour  # noqa: E402


def active_experts(route, observations: np.ndarray, replans: np.ndarray) -> np.ndarray:
    """[T] expert whose plan is executed at each step: the top-1 route at the latest replan."""
    index, _ = route(torch.as_tensor(observations, dtype=torch.float32))
    chosen = index[:, 0].cpu().numpy()
    last = np.maximum.accumulate(np.where(replans, np.arange(len(replans)), 0))
    return chosen[last]


def rollout_experts(route, result, device="cpu") -> list[np.ndarray]:
    """Per episode of a ``RolloutResult``, the active expert at every step (``route``: e.g. ``CoRDEPolicy.route``)."""
    dev_route = lambda obs: route(obs.to(device))  # noqa: E731
    with torch.no_grad():
        return [active_experts(dev_route, o, r) for o, r in zip(result.observations, result.replans)]


def stage_alignment(experts: list[np.ndarray], phases: list[np.ndarray]) -> float:
    """NMI between the active expert and the task's phase, over all steps."""
    return normalized_mutual_information(torch.as_tensor(np.concatenate(experts)),
                                         torch.as_tensor(np.concatenate(phases)))


def plot_usage_along_progress(experts: list[np.ndarray], progress: list[np.ndarray], *, n_experts: int,
                              path: str | Path,
                              label: str = "progress", bins: int = 28) -> Path:
    """Share of steps per expert as a function of the task's progress (``Task.progress``)."""
    z = np.concatenate(experts)
    x = np.concatenate(progress)
    edges = np.linspace(x.min(), x.max() + 1e-9, bins + 1)
    which = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
    counts = np.zeros((bins, n_experts))
    np.add.at(counts, (which, z), 1)
    occupied = counts.sum(1) > 0  # bins no rollout reached are left out, not drawn as zero
    share = counts[occupied] / counts[occupied].sum(1, keepdims=True)
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.stackplot(((edges[:-1] + edges[1:]) / 2)[occupied], share.T,
                 colors=[label_colour(k, n_experts) for k in range(n_experts)],
                 labels=[f"expert {k}" for k in range(n_experts)])
    ax.set_xlabel(label)
    ax.set_ylabel("share of steps")
    ax.legend(fontsize=6, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.25))
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def usage_by_group(experts: list[np.ndarray], groups: np.ndarray, *, n_groups: int, n_experts: int) -> np.ndarray:
    """[G, K]: per group (a sub-task), the share of its episodes' steps each expert drove."""
    counts = np.zeros((n_groups, n_experts))
    for e, g in zip(experts, groups):
        np.add.at(counts[int(g)], e, 1)
    return counts / np.maximum(counts.sum(1, keepdims=True), 1)


def plot_usage_by_group(usage: np.ndarray, names: list[str], path: str | Path, title: str = "") -> Path:
    """A tasks x experts heatmap of ``usage_by_group``."""
    fig, ax = plt.subplots(figsize=(1.2 + 0.45 * usage.shape[1], 0.9 + 0.32 * len(names)))
    image = ax.imshow(usage, cmap="viridis", vmin=0, vmax=1, aspect="auto")
    ax.set_xticks(range(usage.shape[1]), [str(k) for k in range(usage.shape[1])])
    ax.set_yticks(range(len(names)), names, fontsize=7)
    ax.set_xlabel("expert")
    fig.suptitle(title or "share of each task's rollout steps per expert", fontsize=8)  # over the labels too
    fig.colorbar(image, ax=ax, fraction=0.04)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_concepts_experts_tasks(concepts_by_task: np.ndarray, mapping: np.ndarray, *, experts_by_task: np.ndarray,
                                names: list[str], path: str | Path) -> Path:
    """Three heatmaps side by side: tasks x concepts (mean p(c|o) on each task's demonstration windows),
    concepts x experts (P_CE) and tasks x experts (share of each task's rollout steps)."""
    panels = ((concepts_by_task, "concept", names, "tasks x concepts: mean p(c|o), demos"),
              (mapping, "expert", [str(c) for c in range(mapping.shape[0])], "concepts x experts: P_CE(z|c)"),
              (experts_by_task, "expert", names, "tasks x experts: rollout steps"))
    fig, axes = plt.subplots(1, 3, figsize=(15, 0.9 + 0.32 * len(names)), gridspec_kw={"wspace": 0.8})
    for ax, (values, xlabel, rows, title) in zip(axes, panels):
        image = ax.imshow(values, cmap="viridis", vmin=0, vmax=1, aspect="auto")
        ax.set_xticks(range(values.shape[1]), [str(k) for k in range(values.shape[1])], fontsize=7)
        ax.set_yticks(range(len(rows)), rows, fontsize=7)
        ax.set_xlabel(xlabel)
        ax.set_title(title, fontsize=8)
    fig.colorbar(image, ax=axes, fraction=0.02)
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
