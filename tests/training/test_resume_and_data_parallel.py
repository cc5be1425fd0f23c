"""The training loop across processes: a SIGKILLed run resumed with resume=true ends bit-identical to an
uninterrupted one, and 2-process gloo data parallelism equals one process with the same global batch."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

RUNNER = Path(__file__).with_name("runner.py")
ENV = dict(os.environ, OMP_NUM_THREADS="1")


def run(*args, torchrun: bool = False) -> subprocess.CompletedProcess:
    launcher = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"] \
        if torchrun else [sys.executable]
    return subprocess.run([*launcher, str(RUNNER), *map(str, args)], capture_output=True, text=True, env=ENV,
                          timeout=300)


def weights(path):
    return torch.load(path, weights_only=False)


def assert_same(a: dict, b: dict, atol: float = 0.0) -> float:
    worst = 0.0
    for part in a:
        assert a[part].keys() == b[part].keys()
        for k, v in a[part].items():
            if v.is_floating_point():
                worst = max(worst, (v - b[part][k]).abs().max().item())
            else:
                assert torch.equal(v, b[part][k]), (part, k)
    assert worst <= atol, f"largest difference {worst:g} > {atol:g}"
    return worst


@pytest.mark.parametrize("kind", ["teacher", "corde"])
def test_sigkill_then_resume_ends_bit_identical(tmp_path, kind):
    full = run(kind, tmp_path / "full.pt", "--steps", 12, "--every", 4, "--state", tmp_path / "a.pt")
    assert full.returncode == 0, full.stderr[-2000:]
    state = tmp_path / "b.pt"
    killed = run(kind, tmp_path / "never.pt", "--steps", 12, "--every", 4, "--state", state, "--kill-at", 9)
    assert killed.returncode == -9, killed.stderr[-2000:]
    assert state.exists() and not (tmp_path / "never.pt").exists()
    assert torch.load(state, weights_only=False)["step"] == 8  # the last checkpoint before the kill
    resumed = run(kind, tmp_path / "resumed.pt", "--steps", 12, "--every", 4, "--state", state, "--resume")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert_same(weights(tmp_path / "full.pt"), weights(tmp_path / "resumed.pt"), atol=0.0)
    # without resume the same killed state would be trained over from step 0: not what resume gives
    fresh = run(kind, tmp_path / "fresh.pt", "--steps", 12, "--every", 0)
    assert fresh.returncode == 0
    assert_same(weights(tmp_path / "full.pt"), weights(tmp_path / "fresh.pt"))  # deterministic from scratch too


@pytest.mark.parametrize("kind", ["teacher", "corde"])
def test_two_gloo_ranks_equal_one_process_with_the_same_global_batch(tmp_path, kind):
    single = run(kind, tmp_path / "one.pt", "--steps", 6, "--batch", 16)
    assert single.returncode == 0, single.stderr[-2000:]
    ddp = run(kind, tmp_path / "two.pt", "--steps", 6, "--batch", 16, torchrun=True)
    assert ddp.returncode == 0, ddp.stderr[-3000:]
    one, two = weights(tmp_path / "one.pt"), weights(tmp_path / "two.pt")
    # float sums in another order only: Adam's first steps (m / sqrt(v) of near-zero gradients) magnify
    # them to ~1e-5 after 6 steps at lr 1e-3, while a different batch moves weights by ~1e-3 (below)
    close = assert_same(one, two, atol=1e-4)
    if kind == "corde":  # P_CE moved (eta 0.5 per step), the same on both: the counts were summed over ranks
        mapping = [k for k in one["policy"] if k.endswith("mapping")]
        assert len(mapping) == 1
        assert (one["policy"][mapping[0]] - one["start"]["mapping"]).abs().max() > 1e-2
    half = run(kind, tmp_path / "half.pt", "--steps", 6, "--batch", 8)  # one rank's shard alone differs
    assert half.returncode == 0
    apart = assert_same(one, weights(tmp_path / "half.pt"), atol=float("inf"))
    assert apart > 20 * max(close, 1e-5), (apart, close)
