"""Which expert drove each step of a rollout, and how that lines up with the task's stages."""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from corde_rl.metrics.concepts import normalized_mutual_information  # noqa: E402
from corde_rl.metrics.rollouts import RolloutResult  # noqa: E402


def active_experts(route, observations: np.ndarray, replans: np.ndarray) -> np.ndarray:
    """[T] expert whose plan is executed at each step: the top-1 route at the latest replan."""
    index, _ = route(torch.as_tensor(observations, dtype=torch.float32))
    chosen = index[:, 0].cpu().numpy()
    last = np.maximum.accumulate(np.where(replans, np.arange(len(replans)), 0))
    return chosen[last]


def rollout_experts(route, result: RolloutResult, device="cpu") -> list[np.ndarray]:
    if result.observations is None:
        raise ValueError("the rollout result has no observation histories (evaluate_avoiding records them)")
    dev_route = lambda obs: route(obs.to(device))  # noqa: E731
    with torch.no_grad():
        return [active_experts(dev_route, o, r) for o, r in zip(result.observations, result.replans)]


def stage_alignment(experts: list[np.ndarray], paths: list[np.ndarray], phase_of_y) -> float:
    """NMI between the active expert and the demonstrator's phase of the end effector, over all steps."""
    z = np.concatenate(experts)
    phase = np.concatenate([phase_of_y(p[: len(e), 1]) for e, p in zip(experts, paths)])
    return normalized_mutual_information(torch.as_tensor(z), torch.as_tensor(phase))


def plot_usage_along_field(experts: list[np.ndarray], paths: list[np.ndarray], n_experts: int, path: str | Path,
                           y_range=(-0.3, 0.4), bins: int = 28) -> Path:
    """Share of steps per expert as a function of the end effector's y (the task's progress)."""
    z = np.concatenate(experts)
    y = np.concatenate([p[: len(e), 1] for e, p in zip(experts, paths)])
    edges = np.linspace(*y_range, bins + 1)
    which = np.clip(np.digitize(y, edges) - 1, 0, bins - 1)
    counts = np.zeros((bins, n_experts))
    np.add.at(counts, (which, z), 1)
    occupied = counts.sum(1) > 0  # bins no rollout reached are left out, not drawn as zero
    share = counts[occupied] / counts[occupied].sum(1, keepdims=True)
    fig, ax = plt.subplots(figsize=(6, 3.2))
    cmap = plt.get_cmap("tab10" if n_experts <= 10 else "tab20", n_experts)
    ax.stackplot(((edges[:-1] + edges[1:]) / 2)[occupied], share.T, colors=[cmap(k) for k in range(n_experts)],
                 labels=[f"expert {k}" for k in range(n_experts)])
    ax.set_xlabel("end-effector y (m): progress from the start to the finish line (y > 0.35)")
    ax.set_ylabel("share of steps")
    ax.set_xlim(*y_range)
    ax.legend(fontsize=6, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.25))
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
