import pytest
import torch
import torch.nn.functional as F
from tensordict import TensorDict

from corde_rl.concepts.himacon import HiMaConEncoder, HiMaConLoss, spherical_kmeans
from corde_rl.concepts.reference import OracleConcepts, UniformConcepts
from corde_rl.concepts.training import future_histories, shifted_index
from corde_rl.corde.posterior import concept_confidence


def test_spherical_kmeans_recovers_well_separated_directions():
    g = torch.Generator().manual_seed(0)
    centres = F.normalize(torch.randn(3, 5, generator=g), dim=-1)
    points = centres.repeat_interleave(40, 0) + 0.05 * torch.randn(120, 5, generator=g)
    found = spherical_kmeans(points, 3, generator=torch.Generator().manual_seed(1))
    assert torch.allclose(found.norm(dim=-1), torch.ones(3), atol=1e-5)
    cos = centres @ found.T
    assert (cos.max(-1).values > 0.99).all()  # every true direction has a centroid on it
    with pytest.raises(ValueError, match="at least k"):
        spherical_kmeans(points[:2], 3)


def test_shifted_index_and_future_histories_stay_inside_each_episode():
    ds = TensorDict({"episode": torch.tensor([0, 0, 0, 1, 1]), "observation": torch.arange(5.0)[:, None]}, [5])
    assert shifted_index(ds, 2).tolist() == [2, 2, 2, 4, 4]
    assert shifted_index(ds, -1).tolist() == [0, 0, 1, 3, 3]
    assert future_histories(ds, 2, 1)[:, :, 0].tolist() == [[0, 1], [1, 2], [2, 2], [3, 4], [4, 4]]


def test_himacon_losses_train_the_encoder_and_centroids_give_a_distribution():
    torch.manual_seed(0)
    enc = HiMaConEncoder(obs_dim=4, n_obs_steps=2, n_concepts=3, d_model=16, n_layers=1, n_heads=2, d_concept=4)
    loss = HiMaConLoss(enc, obs_dim=4, modalities=((0, 2), (2, 4)), horizons=(1, 2))
    obs = torch.randn(32, 2, 4)
    parts = loss(obs, [obs + 0.1, obs + 0.2])
    assert set(parts) == {"cross_modal", "subgoal", "repulsion"}
    sum(parts.values()).backward()
    assert enc.head.weight.grad is not None and enc.head.weight.grad.abs().sum() > 0
    enc.fit_centroids(enc.vectors(obs).detach())
    p = enc(obs)
    assert torch.allclose(p.sum(-1), torch.ones(32), atol=1e-5)
    with pytest.raises(ValueError, match="modalities"):
        HiMaConLoss(enc, obs_dim=4, modalities=((0, 2), (1, 4)), horizons=(1,))


def test_oracle_is_the_demonstrators_phase_rule_and_none_has_zero_confidence():
    import numpy as np

    from corde_envs.avoiding.demonstrator import phase_of_y
    from corde_envs.avoiding.geometry import LAYER_Y
    oracle = OracleConcepts(LAYER_Y, coordinate=3)
    y = torch.linspace(-0.3, 0.4, 50)
    obs = torch.zeros(50, 2, 4)
    obs[:, -1, 3] = y
    assert oracle(obs).argmax(-1).tolist() == phase_of_y(y.numpy().astype(np.float64)).tolist()
    assert torch.allclose(concept_confidence(oracle(obs)), torch.ones(50))
    assert torch.allclose(concept_confidence(UniformConcepts(5)(obs)), torch.zeros(50), atol=1e-6)
    with pytest.raises(ValueError, match="increasing"):
        OracleConcepts((0.3, 0.1), 3)
