import h5py
import numpy as np
import pytest
import torch

from corde_rl.data.dataset import demos_to_tensordict
from corde_rl.data.hdf5 import read_hdf5, write_hdf5


def dataset():
    rng = np.random.default_rng(0)
    demos = [{"observation": rng.normal(size=(n, 5)).astype(np.float32), "action": rng.normal(size=(n, 2)),
              "phase": rng.integers(0, 3, n), "mode": i % 2, "task": i % 3} for i, n in enumerate([4, 7, 1, 5])]
    return demos_to_tensordict(demos)


def test_round_trip_is_exact(tmp_path):
    td = dataset()
    back = read_hdf5(write_hdf5(td, tmp_path / "demos.hdf5", env_args={"env_name": "toy"}))
    assert sorted(map(str, back.keys(True, True))) == sorted(map(str, td.keys(True, True)))
    for key in td.keys(True, True):
        assert torch.equal(back[key], td[key]), key
    with h5py.File(tmp_path / "demos.hdf5") as f:
        assert f["data"].attrs["total"] == 17 and f["data/demo_1"].attrs["num_samples"] == 7
        assert f["data/demo_1/obs/observation"].shape == (7, 5) and f["data/demo_1"].attrs["mode"] == 1


def test_reads_a_users_file_with_several_obs_keys(tmp_path):
    path = tmp_path / "user.hdf5"
    with h5py.File(path, "w") as f:
        for i, n in ((10, 3), (2, 4)):  # demo_10 after demo_2: by number, not by name
            g = f.create_group(f"data/demo_{i}")
            g.create_dataset("actions", data=np.full((n, 7), i, dtype=np.float64))
            g.create_dataset("obs/eef_pos", data=np.full((n, 3), i))
            g.create_dataset("obs/gripper", data=np.full((n, 2, 1), -i))
    td = read_hdf5(path, obs_keys=["gripper", "eef_pos"])
    assert td["observation"].shape == (7, 5) and td["action"].shape == (7, 7)
    assert td["observation"][0].tolist() == [-2, -2, 2, 2, 2] and td["episode"].tolist() == [0] * 4 + [1] * 3
    with pytest.raises(ValueError, match="lacks \\['wrist'\\]"):
        read_hdf5(path, obs_keys=["wrist"])
    with pytest.raises(FileNotFoundError):
        read_hdf5(tmp_path / "none.hdf5")
    with h5py.File(tmp_path / "empty.hdf5", "w") as f:
        f.create_group("data")
    with pytest.raises(ValueError, match="no demo_<i> groups"):
        read_hdf5(tmp_path / "empty.hdf5")


def test_a_malformed_file_or_demo_is_named(tmp_path):
    garbage = tmp_path / "garbage.hdf5"
    garbage.write_bytes(b"not an hdf5 file at all" * 20)
    with pytest.raises(ValueError, match=r"garbage\.hdf5 is not a readable HDF5 file"):
        read_hdf5(garbage)
    path = tmp_path / "uneven.hdf5"
    with h5py.File(path, "w") as f:
        ok = f.create_group("data/demo_0")
        ok.create_dataset("actions", data=np.zeros((4, 2)))
        ok.create_dataset("obs/state", data=np.zeros((4, 3)))
        bad = f.create_group("data/demo_1")
        bad.create_dataset("actions", data=np.zeros((5, 2)))
        bad.create_dataset("obs/state", data=np.zeros((3, 3)))  # 3 observations for 5 actions
    with pytest.raises(ValueError, match=r"uneven\.hdf5: data/demo_1 is malformed: obs/state has 3 steps, 'actions' 5"):
        read_hdf5(path)
    nan = tmp_path / "nan.hdf5"
    with h5py.File(nan, "w") as f:
        g = f.create_group("data/demo_0")
        g.create_dataset("actions", data=np.full((3, 2), np.nan))
        g.create_dataset("obs/state", data=np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"nan\.hdf5: .*'action'.* NaN/inf"):
        read_hdf5(nan)
