"""Pictures over a task's scene (the task draws its own scene: ``task.draw_scene(ax)``).

Colours: label ``k`` of ``n`` (an expert, a concept) has ``label_colour(k, n)`` in every figure,
whatever subset of labels a figure shows.
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def label_colour(k: int, n: int):
    """The colour of label ``k`` out of ``n`` (the same in every figure of the run)."""
    return plt.get_cmap("tab10" if n <= 10 else "tab20", max(n, 1))(int(k) % max(n, 1))


def _finish(fig, ax, path, title: str) -> Path:
    ax.set_title(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _scene(task):
    fig, ax = plt.subplots(figsize=(5, 6))
    task.draw_scene(ax)
    ax.set_aspect("equal")
    return fig, ax


def plot_rollouts(task, paths, *, success, modes, path: str | Path, title: str = "", max_paths: int = 480) -> Path:
    """Successful paths coloured by mode (one colour for all when the task has no modes), failures in red."""
    fig, ax = _scene(task)
    n_modes = task.n_modes or 1
    modes = np.zeros(len(paths), dtype=int) if modes is None else np.asarray(modes)
    for p, ok, m in list(zip(paths, success, modes))[:max_paths]:
        p = np.asarray(p)
        colour = plt.get_cmap("tab20", n_modes)(int(m) % n_modes) if ok else "red"
        ax.plot(p[:, 0], p[:, 1], color=colour, lw=0.7 if ok else 0.9, alpha=0.6 if ok else 0.8)
    return _finish(fig, ax, path, title or f"success {np.mean(success):.2f}")


def plot_mapping(mapping, path: str | Path) -> Path:
    """Heatmap of P_CE(z|c): concepts as rows, experts as columns."""
    mapping = np.asarray(mapping)
    fig, ax = plt.subplots(figsize=(1 + 0.5 * mapping.shape[1], 1 + 0.4 * mapping.shape[0]))
    im = ax.imshow(mapping, cmap="viridis", vmin=0, vmax=max(float(mapping.max()), 1e-6))
    ax.set_xlabel("expert z")
    ax.set_ylabel("concept c")
    fig.colorbar(im, ax=ax, fraction=0.05)
    return _finish(fig, ax, path, "P_CE(z | c)")


def plot_labels_on_paths(task, xy, *, labels, n_labels: int, path: str | Path, title: str = "",
                         legend: str = "concept") -> Path:
    """Points of trajectories over the scene, coloured by a per-step label in [0, n_labels)."""
    xy, labels = np.asarray(xy), np.asarray(labels)
    fig, ax = _scene(task)
    for value in np.unique(labels):
        rows = labels == value
        ax.scatter(xy[rows, 0], xy[rows, 1], s=1.5, color=label_colour(value, n_labels), label=f"{legend} {value}",
                   zorder=2)
    ax.legend(loc="lower left", fontsize=6, markerscale=5, ncol=2)
    return _finish(fig, ax, path, title)
