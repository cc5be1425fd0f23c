"""Mode statistics of rollouts: D3IL's task entropy and mode histograms."""
import math

import numpy as np


def mode_histogram(modes, n_modes: int) -> np.ndarray:
    modes = np.asarray(modes, dtype=np.int64)
    if modes.size and (modes.min() < 0 or modes.max() >= n_modes):
        raise ValueError(f"modes must be in [0, {n_modes}), got range [{modes.min()}, {modes.max()}]")
    return np.bincount(modes, minlength=n_modes)


def task_entropy(modes, n_modes: int) -> float:
    """-sum_m p(m) log p(m) / log(n_modes) over the given (successful) rollouts' modes; 0 if none."""
    counts = mode_histogram(modes, n_modes)
    total = counts.sum()
    if total == 0:
        return 0.0
    p = counts[counts > 0] / total
    return float(-(p * np.log(p)).sum() / math.log(n_modes))
