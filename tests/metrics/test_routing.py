import math

import torch

from corde_rl.metrics.routing import routing_diagnostics


def test_collapse_confident_and_uniform_routing():
    collapsed = routing_diagnostics(torch.tensor([[1.0, 0.0, 0.0, 0.0]] * 8))
    assert collapsed["ppl"] == 1.0 and collapsed["h_route"] == 0.0
    confident = routing_diagnostics(torch.eye(4).repeat(2, 1), torch.full((8, 4), 0.25))
    assert math.isclose(confident["ppl"], 4.0, rel_tol=1e-6) and confident["h_route"] == 0.0
    assert math.isclose(confident["h_post"], math.log(4), rel_tol=1e-6)
    uniform = routing_diagnostics(torch.full((8, 4), 0.25))
    assert math.isclose(uniform["ppl"], 4.0, rel_tol=1e-6) and math.isclose(uniform["h_route"], math.log(4), rel_tol=1e-6)


def test_mapping_information_is_one_for_an_assignment_zero_for_shared_rows_and_the_mutual_information():
    from corde_rl.metrics.routing import mapping_information

    concepts = torch.tensor([[0.7, 0.3], [0.1, 0.9]])  # p(c) = (0.4, 0.6)
    assert abs(mapping_information(concepts, torch.tensor([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])) - 1.0) < 1e-6
    assert abs(mapping_information(concepts, torch.tensor([[0.2, 0.3, 0.5]] * 2))) < 1e-6
    mapping = torch.tensor([[0.8, 0.2, 0.0], [0.1, 0.1, 0.8]])
    p_c = torch.tensor([0.4, 0.6])
    joint = p_c[:, None] * mapping
    p_z = joint.sum(0)
    by_hand = sum(float(joint[c, z] * torch.log(joint[c, z] / (p_c[c] * p_z[z])))
                  for c in range(2) for z in range(3) if joint[c, z] > 0)
    h_c = float(-(p_c * p_c.log()).sum())
    assert abs(mapping_information(concepts, mapping) - by_hand / h_c) < 1e-6
