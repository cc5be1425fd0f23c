"""The training loop in one process: checkpoints that survive damage, clear errors, non-finite stops."""
import pytest
import torch
from torch import nn

from corde_rl.training.loop import CheckpointSpec, NonFiniteError, OptimSpec, ResumeError, TrainingLoop
from corde_rl.utils.checkpoint import CheckpointError


def toy_loop(spec=None, steps=6, lr=0.1, make_nan_at=None):
    torch.manual_seed(0)
    net = nn.Linear(3, 1)
    loop = TrainingLoop("toy", steps=steps, modules={"net": net}, optimizers={"main": OptimSpec(net.parameters(), lr=lr)},
                        ema={"net": (net, 0.5)}, checkpoint=spec, progress=False, log_every=1)

    def update(step):
        x = torch.randn(8, 3)
        loss = (net(x) - x.sum(-1, keepdim=True)).pow(2).mean()
        if step == make_nan_at:
            loss = loss * float("nan")
        loop.step("main", loss)
        return {"loss": loss.detach()}

    return loop, update, net


def test_checkpoints_keep_the_one_before_and_resume_continues(tmp_path):
    spec = CheckpointSpec(tmp_path / "state.pt", every=2, config={"a": 1})
    loop, update, net = toy_loop(spec)
    loop.run(update)
    assert torch.load(spec.path, weights_only=False)["step"] == 4
    assert torch.load(spec.previous, weights_only=False)["step"] == 2
    resumed, update2, net2 = toy_loop(CheckpointSpec(tmp_path / "state.pt", every=2, resume=True, config={"a": 1}))
    resumed.run(update2)
    assert resumed.start_step == 4
    assert all(torch.equal(a, b) for a, b in zip(net.state_dict().values(), net2.state_dict().values()))


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_a_damaged_checkpoint_is_named_and_the_previous_survives(tmp_path, damage):
    spec = CheckpointSpec(tmp_path / "state.pt", every=2)
    loop, update, _ = toy_loop(spec)
    loop.run(update)
    good = spec.previous.read_bytes()
    data = spec.path.read_bytes()
    spec.path.write_bytes(data[: len(data) // 3] if damage == "truncate" else b"not a checkpoint" * 10)
    again, update2, _ = toy_loop(CheckpointSpec(tmp_path / "state.pt", every=2, resume=True))
    with pytest.raises(CheckpointError, match=r"state\.pt .*damaged.*state\.prev\.pt.* is intact"):
        again.run(update2)
    assert spec.previous.read_bytes() == good


def test_a_checkpoint_of_another_run_is_refused(tmp_path):
    loop, update, _ = toy_loop(CheckpointSpec(tmp_path / "state.pt", every=2, config={"lr": 0.1}))
    loop.run(update)
    other, update2, _ = toy_loop(CheckpointSpec(tmp_path / "state.pt", every=2, resume=True, config={"lr": 0.2}))
    with pytest.raises(ResumeError, match="config differs"):
        other.run(update2)
    longer, update3, _ = toy_loop(CheckpointSpec(tmp_path / "state.pt", every=2, resume=True, config={"lr": 0.1}),
                                  steps=10)
    with pytest.raises(ResumeError, match="runs 6 steps, this run 10"):
        longer.run(update3)


def test_a_nan_loss_stops_naming_the_step(tmp_path):
    loop, update, _ = toy_loop(CheckpointSpec(tmp_path / "state.pt", every=2), make_nan_at=3)
    with pytest.raises(NonFiniteError, match="'main' loss is nan at step 3"):
        loop.run(update)


def test_a_diverged_weight_stops_before_anything_is_returned():
    loop, update, net = toy_loop(steps=3)

    def diverging(step):
        out = update(step)
        if step == 2:  # after the last step's loss: only the final weight check can see it
            with torch.no_grad():
                net.weight[0, 0] = float("inf")
        return out

    with pytest.raises(NonFiniteError, match="weight 'weight' is not finite after 3 steps"):
        loop.run(diverging)
