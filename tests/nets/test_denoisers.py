import pytest
import torch

from corde_rl.nets import DiffusionTransformer, make_denoiser


@pytest.mark.parametrize("kind", ["transformer", "mlp"])
def test_leading_expert_dimension_equals_per_slice_calls(kind):
    net = make_denoiser(kind, action_dim=2, obs_dim=4, horizon=8, n_obs_steps=2)
    x, o, t = torch.randn(3, 5, 8, 2), torch.randn(3, 5, 2, 4), torch.randint(0, 50, (3, 5))
    out = net(x, o, t)
    for k in range(3):
        assert torch.allclose(out[k], net(x[k], o[k], t[k]), atol=1e-5)


def test_transformer_conditions_on_observation_and_timestep():
    net = DiffusionTransformer(action_dim=2, obs_dim=4, horizon=8, n_obs_steps=2)
    x, o, t = torch.randn(2, 8, 2), torch.randn(2, 2, 4), torch.tensor([3, 3])
    base = net(x, o, t)
    assert not torch.allclose(base, net(x, o + 1.0, t))
    assert not torch.allclose(base, net(x, o, t + 20))


def test_bad_sizes_rejected():
    with pytest.raises(ValueError, match="divisible"):
        DiffusionTransformer(action_dim=2, obs_dim=4, horizon=8, n_obs_steps=2, d_model=30, n_heads=4)
    with pytest.raises(ValueError, match="horizon must be >= 1"):
        DiffusionTransformer(action_dim=2, obs_dim=4, horizon=0, n_obs_steps=2)
