import numpy as np
import pytest

from corde_envs.avoiding import N_MODES, AvoidingDemonstrator, AvoidingTask, DemoConfig, mode_of_path
from corde_envs.avoiding.geometry import FINISH_Y, OBSTACLES, ROD_RADIUS
from corde_rl.metrics import task_entropy


@pytest.fixture(scope="module")
def demos():
    return AvoidingDemonstrator(DemoConfig(n_demos=48, seed=3)).generate()


def test_all_modes_balanced_and_high_entropy(demos):
    modes = [d["mode"] for d in demos]
    assert np.bincount(modes, minlength=N_MODES).tolist() == [2] * N_MODES
    assert task_entropy(modes, N_MODES) >= 0.999


def test_replayed_demos_succeed_without_contact_in_their_mode(demos):
    task = AvoidingTask(len(demos))
    task.reset()
    longest = max(len(d["action"]) for d in demos)
    done = np.zeros(len(demos), dtype=bool)
    success = np.zeros(len(demos), dtype=bool)
    paths = [[] for _ in demos]
    for t in range(longest):
        act = np.stack([d["action"][min(t, len(d["action"]) - 1)] for d in demos])
        res = task.step(act)
        for i in np.nonzero(~done)[0]:
            paths[i].append(res.observation[i, 2:])
        assert not res.collision[~done].any()
        success |= res.success & ~done
        done |= res.success | res.collision
    assert success.all()
    for d, p in zip(demos, paths):
        p = np.asarray(p)
        assert mode_of_path(p) == d["mode"]
        clearance = np.linalg.norm(p[:, None] - OBSTACLES[None, :, :2], axis=-1) - OBSTACLES[:, 2] - ROD_RADIUS
        assert clearance.min() > 0.005
        assert p[-1, 1] > FINISH_Y


def test_demos_are_varied_not_copies(demos):
    same_mode = [d for d in demos if d["mode"] == demos[0]["mode"]]
    a, b = same_mode[:2]
    n = min(len(a["action"]), len(b["action"]))
    assert np.abs(a["action"][:n] - b["action"][:n]).max() > 1e-3
    lengths = [len(d["action"]) for d in demos]
    assert max(lengths) - min(lengths) >= 10


def test_mode_distribution_is_configurable():
    probs = [0.0] * N_MODES
    probs[5], probs[17] = 1.0, 3.0
    demos = AvoidingDemonstrator(DemoConfig(n_demos=8, mode_probs=probs)).generate()
    assert sorted(d["mode"] for d in demos) == [5, 5, 17, 17, 17, 17, 17, 17]


def test_bad_mode_probs_rejected():
    with pytest.raises(ValueError, match="mode_probs"):
        DemoConfig(mode_probs=[1.0, 2.0])
