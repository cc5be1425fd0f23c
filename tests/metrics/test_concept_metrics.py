import math

import pytest
import torch

from corde_rl.metrics.concepts import normalized_mutual_information as nmi


def test_nmi_is_one_for_relabelled_partitions_and_zero_for_independent_ones():
    a = torch.tensor([0, 0, 1, 1, 2, 2])
    assert nmi(a, torch.tensor([5, 5, 3, 3, 9, 9])) == pytest.approx(1.0)
    # a crossed with b: every joint cell has equal mass, so I = 0
    a, b = torch.tensor([0, 0, 1, 1]), torch.tensor([0, 1, 0, 1])
    assert nmi(a, b) == pytest.approx(0.0, abs=1e-12)


def test_nmi_on_a_hand_computed_case():
    a, b = torch.tensor([0, 0, 1, 1]), torch.tensor([0, 0, 0, 1])
    h_a = math.log(2)
    h_b = -(0.75 * math.log(0.75) + 0.25 * math.log(0.25))
    mi = h_b - 0.5 * math.log(2)  # H(b) - H(b|a): b is fixed given a=0, a coin given a=1
    assert nmi(a, b) == pytest.approx(mi / ((h_a + h_b) / 2))
    with pytest.raises(ValueError, match="1-d"):
        nmi(a, b[:3])
