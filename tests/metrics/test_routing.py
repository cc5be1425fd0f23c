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
