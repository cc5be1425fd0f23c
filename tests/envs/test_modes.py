import itertools

import numpy as np
import pytest

from corde_envs.avoiding import N_MODES, mode_index, mode_layers, mode_of_path
from corde_envs.avoiding.demonstrator import GAP_CENTRES
from corde_envs.avoiding.geometry import LAYER_Y


def handcrafted_path(l1, l2, l3, step=0.005):
    """Piecewise-linear path: vertical through each chosen gap, diagonal between layers."""
    knots_y = [-0.28, LAYER_Y[0] - 0.03, LAYER_Y[0] + 0.03, LAYER_Y[1] - 0.03, LAYER_Y[1] + 0.03,
               LAYER_Y[2] - 0.03, LAYER_Y[2] + 0.03, 0.40]
    xs = [GAP_CENTRES[0][l1], GAP_CENTRES[1][l2], GAP_CENTRES[2][l3]]
    knots_x = [0.525, xs[0], xs[0], xs[1], xs[1], xs[2], xs[2], xs[2]]
    y = np.arange(-0.28, 0.40, step)
    return np.stack([np.interp(y, knots_y, knots_x), y], 1)


@pytest.mark.parametrize("l1,l2,l3", list(itertools.product(range(2), range(3), range(4))))
def test_every_mode_identified(l1, l2, l3):
    assert mode_of_path(handcrafted_path(l1, l2, l3)) == l1 * 12 + l2 * 4 + l3


def test_mode_index_roundtrip_covers_24_modes():
    assert N_MODES == 24
    assert sorted(mode_index(*mode_layers(m)) for m in range(N_MODES)) == list(range(N_MODES))


def test_path_that_stops_before_layer_three_is_undetermined():
    path = handcrafted_path(0, 1, 2)
    assert mode_of_path(path[path[:, 1] < 0.2]) == -1


def test_left_and_right_are_not_swapped():
    # far left everywhere is mode 0; far right everywhere is the last mode
    assert mode_of_path(handcrafted_path(0, 0, 0)) == 0
    assert mode_of_path(handcrafted_path(1, 2, 3)) == N_MODES - 1
