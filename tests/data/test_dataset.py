import pytest
import torch

from corde_envs.avoiding import AvoidingDemonstrator, DemoConfig
from corde_rl.data.dataset import demos_to_tensordict, load_dataset, save_dataset, training_view, validate_dataset


@pytest.fixture(scope="module")
def dataset():
    return demos_to_tensordict(AvoidingDemonstrator(DemoConfig(n_demos=4)).generate())


def test_memmap_round_trip_keeps_labels_as_meta(dataset, tmp_path):
    save_dataset(dataset.clone(), tmp_path / "d")
    loaded = load_dataset(tmp_path / "d", obs_dim=4, action_dim=2)
    assert torch.equal(loaded["action"], dataset["action"])
    assert set(loaded["meta"].keys()) == {"mode", "phase"}
    assert "meta" not in training_view(loaded).keys()


def test_nan_names_key_and_shape(dataset):
    bad = dataset.clone()
    bad["observation"][3, 1] = float("nan")
    n = bad.batch_size[0]
    with pytest.raises(ValueError, match=rf"'observation' \(shape \[{n}, 4\]\) has 1 NaN/inf.*rows \[3\]"):
        validate_dataset(bad, 4, 2)


def test_wrong_action_dim_names_found_and_expected(dataset):
    bad = dataset.clone().exclude("action")
    n = bad.batch_size[0]
    bad["action"] = torch.zeros(n, 3)
    with pytest.raises(ValueError, match=rf"'action' has shape \[{n}, 3\], expected \[{n}, 2\]"):
        validate_dataset(bad, 4, 2)


def test_missing_key_is_named(dataset):
    with pytest.raises(ValueError, match=r"missing key\(s\) \['episode'\]"):
        validate_dataset(dataset.exclude("episode"), 4, 2)


def test_interleaved_episodes_rejected(dataset):
    bad = dataset.clone()
    bad["episode"] = torch.arange(bad.batch_size[0]) % 2
    with pytest.raises(ValueError, match="contiguous"):
        validate_dataset(bad)


def test_missing_dataset_path(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_dataset(tmp_path / "nothing")
