import torch

from corde_rl.data.normalizer import Normalizer


def test_fit_maps_range_to_unit_box_and_round_trips():
    x = torch.randn(500, 3) * torch.tensor([0.01, 2.0, 30.0]) + torch.tensor([0.5, -1.0, 7.0])
    norm = Normalizer.fit(x)
    y = norm.normalize(x)
    assert torch.allclose(y.min(0).values, -torch.ones(3), atol=1e-5)
    assert torch.allclose(y.max(0).values, torch.ones(3), atol=1e-5)
    assert torch.allclose(norm.unnormalize(y), x, atol=1e-5)


def test_constant_feature_is_centred_not_blown_up():
    x = torch.stack([torch.full((10,), 3.0), torch.arange(10.0)], 1)
    y = Normalizer.fit(x).normalize(x)
    assert torch.all(y[:, 0] == 0)


def test_statistics_are_buffers_in_state_dict():
    norm = Normalizer.fit(torch.arange(6.0).reshape(3, 2))
    fresh = Normalizer(2)
    fresh.load_state_dict(norm.state_dict())
    assert torch.equal(fresh.low, norm.low) and torch.equal(fresh.high, norm.high)


def test_nan_data_rejected():
    try:
        Normalizer.fit(torch.tensor([[0.0], [float("nan")]]))
    except ValueError as err:
        assert "NaN" in str(err)
    else:
        raise AssertionError("NaN accepted")


def test_the_cached_centre_and_scale_follow_every_change_of_the_statistics():
    import copy

    n = Normalizer.fit(torch.randn(100, 3))
    x = torch.randn(5, 3)
    before = n.normalize(x)
    n.high.mul_(2)  # in place
    after = n.normalize(x)
    assert not torch.allclose(before, after)
    twin = copy.deepcopy(n)
    twin.low.fill_(0.0)
    assert torch.allclose(n.normalize(x), after) and not torch.allclose(twin.normalize(x), after)
    n.load_state_dict({"low": torch.zeros(3), "high": torch.ones(3)})
    torch.testing.assert_close(n.normalize(x), 2 * x - 1)
    torch.testing.assert_close(n.unnormalize(n.normalize(x)), x)
