import torch

from corde_rl.policies import DiffusionPolicy
from corde_rl.utils.checkpoint import load_checkpoint, save_checkpoint


def small_policy(**kw):
    policy = DiffusionPolicy(obs_dim=4, action_dim=2, horizon=8, n_obs_steps=2, n_action_steps=4,
                             denoiser={"kind": "transformer", "d_model": 32, "n_layers": 1, "n_heads": 2},
                             num_diffusion_steps=16, **kw)
    policy.set_normalizers(torch.randn(100, 4) * 0.1, torch.randn(100, 2) * 0.01)
    return policy


def test_round_trip_gives_identical_actions_for_the_same_seed(tmp_path):
    policy = small_policy()
    save_checkpoint(tmp_path / "p.pt", policy, kind="diffusion_policy", config={"note": "test"})
    loaded, payload = load_checkpoint(tmp_path / "p.pt")
    assert payload["config"] == {"note": "test"}
    obs = torch.randn(3, 2, 4) * 0.1
    for sampler in ("ancestral", "ddim"):
        a = policy.sample_chunk(obs, nfe=8, sampler=sampler, generator=torch.Generator().manual_seed(7))
        b = loaded.sample_chunk(obs, nfe=8, sampler=sampler, generator=torch.Generator().manual_seed(7))
        assert torch.equal(a, b)
    c = loaded.sample_chunk(obs, nfe=8, generator=torch.Generator().manual_seed(8))
    assert not torch.equal(a, c)
    assert torch.equal(loaded.action_normalizer.high, policy.action_normalizer.high)


def test_sampled_actions_stay_in_the_data_range():
    policy = small_policy()
    chunk = policy.sample_chunk(torch.zeros(4, 2, 4), nfe=4)
    low, high = policy.action_normalizer.low, policy.action_normalizer.high
    assert chunk.shape == (4, 8, 2)
    assert (chunk >= low - 1e-6).all() and (chunk <= high + 1e-6).all()


def test_failed_save_keeps_the_previous_checkpoint_and_leaves_no_partial_file(tmp_path):
    class Broken(torch.nn.Module):
        hparams = {"x": lambda: None}  # not picklable

    good = small_policy()
    save_checkpoint(tmp_path / "p.pt", good, kind="diffusion_policy")
    try:
        save_checkpoint(tmp_path / "p.pt", Broken(), kind="diffusion_policy")
    except Exception:
        pass
    else:
        raise AssertionError("an unpicklable checkpoint was saved")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.pt"]
    loaded, _ = load_checkpoint(tmp_path / "p.pt")
    assert torch.equal(loaded.action_normalizer.low, good.action_normalizer.low)


def test_bad_settings_and_inputs_fail_clearly():
    import pytest

    with pytest.raises(ValueError, match="n_action_steps"):
        DiffusionPolicy(obs_dim=4, action_dim=2, horizon=4, n_action_steps=5)
    with pytest.raises(ValueError, match="unknown denoiser kind"):
        DiffusionPolicy(obs_dim=4, action_dim=2, denoiser={"kind": "unet"})
    with pytest.raises(ValueError, match=r"observation has shape \[3, 4\], expected \[B, 2, 4\]"):
        small_policy().sample_chunk(torch.zeros(3, 4))


def test_a_checkpoint_of_another_format_kind_task_or_config_says_which(tmp_path):
    import pytest

    from corde_rl.utils.checkpoint import CheckpointError

    save_checkpoint(tmp_path / "p.pt", small_policy(), kind="diffusion_policy", config={"lr": 1}, task="avoiding")
    load_checkpoint(tmp_path / "p.pt", expect_kind="diffusion_policy", expect_task="avoiding", expect_config={"lr": 1})
    with pytest.raises(CheckpointError, match="is a 'diffusion_policy' checkpoint; this entry point needs 'corde'"):
        load_checkpoint(tmp_path / "p.pt", expect_kind="corde")
    with pytest.raises(CheckpointError, match="trained on task 'avoiding', not 'reach'"):
        load_checkpoint(tmp_path / "p.pt", expect_task="reach")
    with pytest.raises(CheckpointError, match="another config"):
        load_checkpoint(tmp_path / "p.pt", expect_config={"lr": 2})
    old = torch.load(tmp_path / "p.pt", weights_only=False)
    del old["format"], old["task"]  # what the code before format 2 wrote
    torch.save(old, tmp_path / "old.pt")
    with pytest.raises(CheckpointError, match="is in format 1, this code reads format 2"):
        load_checkpoint(tmp_path / "old.pt")
