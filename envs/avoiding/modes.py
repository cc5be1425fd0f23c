"""Mode identification by D3IL's 9-bit rule and the mode index used throughout.

Each layer owns one bit per gap (2 + 3 + 4 = 9). While the end-effector's y lies within
``BAND`` of a layer's y, the bit of the gap its x falls in is set. A collision-free path
sets at most one bit per layer (within the band, crossing a split means entering an
obstacle), and a path that crossed all layers sets exactly one: its mode is
``l1 * 12 + l2 * 4 + l3``.
"""
import numpy as np

from corde_envs.avoiding.geometry import LAYER_N_GAPS, LAYER_SPLITS, LAYER_Y

BAND = 0.015
_BIT_OFFSETS = np.cumsum((0,) + LAYER_N_GAPS[:-1])  # (0, 2, 5)
N_BITS = sum(LAYER_N_GAPS)


def mode_index(l1: int, l2: int, l3: int) -> int:
    return (l1 * LAYER_N_GAPS[1] + l2) * LAYER_N_GAPS[2] + l3


def mode_layers(mode: int) -> tuple[int, int, int]:
    l12, l3 = divmod(int(mode), LAYER_N_GAPS[2])
    l1, l2 = divmod(l12, LAYER_N_GAPS[1])
    return l1, l2, l3


class ModeTracker:
    """Accumulates the 9 bits for a batch of paths, one position per call."""

    def __init__(self, batch: int):
        self.bits = np.zeros((batch, N_BITS), dtype=bool)

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.bits[slice(None) if mask is None else mask] = False

    def update(self, xy: np.ndarray) -> None:
        xy = np.atleast_2d(xy)
        for layer, (y0, splits) in enumerate(zip(LAYER_Y, LAYER_SPLITS)):
            inside = np.abs(xy[:, 1] - y0) <= BAND
            gap = np.searchsorted(np.asarray(splits), xy[:, 0])
            rows = np.nonzero(inside)[0]
            self.bits[rows, _BIT_OFFSETS[layer] + gap[rows]] = True

    def modes(self) -> np.ndarray:
        """Mode per path; -1 where a layer has no bit or more than one."""
        out = np.zeros(len(self.bits), dtype=np.int64)
        valid = np.ones(len(self.bits), dtype=bool)
        for layer, n in enumerate(LAYER_N_GAPS):
            layer_bits = self.bits[:, _BIT_OFFSETS[layer]:_BIT_OFFSETS[layer] + n]
            valid &= layer_bits.sum(1) == 1
            out = out * n + layer_bits.argmax(1)
        return np.where(valid, out, -1)


def mode_of_path(path: np.ndarray) -> int:
    """Mode of one path [T, 2] of end-effector positions (-1 if undetermined)."""
    tracker = ModeTracker(1)
    for xy in np.asarray(path):
        tracker.update(xy[None])
    return int(tracker.modes()[0])
