import pytest
import torch


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


def tiny_policy(task):
    """An untrained, tiny diffusion policy for ``task`` (evaluation plumbing tests)."""
    from corde_rl.policies import DiffusionPolicy

    torch.manual_seed(0)
    p = DiffusionPolicy(obs_dim=task.obs_dim, action_dim=task.action_dim, horizon=8, n_obs_steps=2, n_action_steps=4,
                        num_diffusion_steps=8, denoiser={"kind": "transformer", "d_model": 16, "n_layers": 1, "n_heads": 2})
    p.set_normalizers(torch.randn(200, task.obs_dim) * 0.1 + 0.3, torch.randn(200, task.action_dim) * 0.01)
    return p
