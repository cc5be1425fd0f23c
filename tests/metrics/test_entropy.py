import math

import numpy as np
import pytest

from corde_rl.metrics import mode_histogram, task_entropy


def test_uniform_over_all_modes_is_one():
    assert task_entropy(np.repeat(np.arange(24), 5), 24) == pytest.approx(1.0)


def test_single_mode_is_zero_and_no_rollouts_is_zero():
    assert task_entropy([7] * 10, 24) == 0.0
    assert task_entropy([], 24) == 0.0


def test_handcrafted_counts():
    # counts 2, 1, 1 over 24 modes: p = (1/2, 1/4, 1/4)
    expected = -(0.5 * math.log(0.5) + 2 * 0.25 * math.log(0.25)) / math.log(24)
    assert task_entropy([3, 3, 9, 20], 24) == pytest.approx(expected)
    assert mode_histogram([3, 3, 9, 20], 24)[[3, 9, 20]].tolist() == [2, 1, 1]


def test_out_of_range_mode_rejected():
    with pytest.raises(ValueError, match="modes must be in"):
        mode_histogram([0, 24], 24)
