"""Pictures of Avoiding rollouts over the obstacle field."""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from corde_envs.avoiding import FINISH_Y, N_MODES, OBSTACLES, START_XY  # noqa: E402


def draw_field(ax) -> None:
    for x, y, r in OBSTACLES:
        ax.add_patch(plt.Circle((x, y), r, color="0.35", zorder=3))
    ax.axhline(FINISH_Y, color="green", lw=1, ls="--")
    ax.plot(*START_XY, "k*", ms=9, zorder=4)
    ax.set_xlim(0.2, 0.8)
    ax.set_ylim(-0.32, 0.42)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_rollouts(paths, success, modes, path: str | Path, title: str = "", max_paths: int = 480) -> Path:
    """Successful paths coloured by mode, failures in red."""
    fig, ax = plt.subplots(figsize=(5, 6))
    draw_field(ax)
    cmap = plt.get_cmap("tab20", N_MODES)
    for p, ok, m in list(zip(paths, success, modes))[:max_paths]:
        p = np.asarray(p)
        if ok:
            ax.plot(p[:, 0], p[:, 1], color=cmap(int(m) % N_MODES), lw=0.7, alpha=0.6)
        else:
            ax.plot(p[:, 0], p[:, 1], color="red", lw=0.9, alpha=0.8)
    ax.set_title(title or f"success {np.mean(success):.2f}")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_mapping(mapping, path: str | Path) -> Path:
    """Heatmap of P_CE(z|c): concepts as rows, experts as columns."""
    mapping = np.asarray(mapping)
    fig, ax = plt.subplots(figsize=(1 + 0.5 * mapping.shape[1], 1 + 0.4 * mapping.shape[0]))
    im = ax.imshow(mapping, cmap="viridis", vmin=0, vmax=max(float(mapping.max()), 1e-6))
    ax.set_xlabel("expert z")
    ax.set_ylabel("concept c")
    ax.set_title("P_CE(z | c)")
    fig.colorbar(im, ax=ax, fraction=0.05)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_labels_on_paths(xy, labels, path: str | Path, title: str = "", legend: str = "concept") -> Path:
    """Points of trajectories over the field, coloured by a per-step label (concept, expert)."""
    xy, labels = np.asarray(xy), np.asarray(labels)
    fig, ax = plt.subplots(figsize=(5, 6))
    draw_field(ax)
    n = int(labels.max()) + 1 if len(labels) else 1
    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20", n)
    for value in range(n):
        rows = labels == value
        ax.scatter(xy[rows, 0], xy[rows, 1], s=1.5, color=cmap(value), label=f"{legend} {value}", zorder=2)
    ax.legend(loc="lower left", fontsize=6, markerscale=5, ncol=2)
    ax.set_title(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
