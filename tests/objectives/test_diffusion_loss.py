import pytest
import torch
from tensordict import TensorDict

from corde_rl.objectives import DiffusionLoss
from corde_rl.policies import DiffusionPolicy


def make(prediction_type="epsilon"):
    policy = DiffusionPolicy(obs_dim=3, action_dim=2, horizon=4, n_obs_steps=1, n_action_steps=2,
                             denoiser={"kind": "mlp", "hidden": 64, "n_layers": 2}, num_diffusion_steps=10,
                             prediction_type=prediction_type)
    policy.set_normalizers(torch.randn(64, 3), torch.randn(64, 2))
    return policy, DiffusionLoss(policy)


@pytest.mark.parametrize("prediction_type", ["epsilon", "sample"])
def test_loss_falls_when_fitting_a_fixed_batch(prediction_type):
    policy, loss = make(prediction_type)
    td = TensorDict({"observation": torch.randn(64, 1, 3), "action": torch.randn(64, 4, 2)}, [64])
    opt = torch.optim.Adam(policy.parameters(), 3e-3)
    first = None
    for step in range(300):
        value = loss(td)["loss_diffusion"]
        first = value.item() if first is None else first
        opt.zero_grad()
        value.backward()
        opt.step()
    with torch.no_grad():
        last = torch.stack([loss(td)["loss_diffusion"] for _ in range(20)]).mean().item()
    assert last < 0.6 * first


def test_loss_only_touches_policy_parameters_and_keys_are_remappable():
    policy, loss = make()
    loss.set_keys(observation="obs", action="act")
    td = TensorDict({"obs": torch.randn(8, 1, 3), "act": torch.randn(8, 4, 2)}, [8])
    loss(td)["loss_diffusion"].backward()
    assert all(p.grad is not None for p in policy.denoiser.parameters())
    assert all(not b.requires_grad for b in policy.buffers())


def test_wrong_action_shape_is_named():
    _, loss = make()
    td = TensorDict({"observation": torch.randn(8, 1, 3), "action": torch.randn(8, 5, 2)}, [8])
    with pytest.raises(ValueError, match=r"'action' has shape \[8, 5, 2\], expected \[B, 4, 2\]"):
        loss(td)
