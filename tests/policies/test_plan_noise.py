"""AR(1) plan noise (``noise_persistence``): held by the actor's primer, correlated across plans."""
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase

from corde_rl.diffusion.samplers import sample
from corde_rl.diffusion.schedule import NoiseSchedule
from corde_rl.envs.transforms import policy_env
from corde_rl.evaluation.rollouts import evaluate
from corde_rl.policies import ChunkedActor
from corde_rl.tasks.registry import get_task

H, A = 5, 2


class NoiseAsPlan(TensorDictModuleBase):
    """action_plan = the plan noise it is given; records every batch of noise it sees."""

    in_keys, out_keys = ["observation", "plan_noise"], ["action_plan"]

    def __init__(self):
        super().__init__()
        self.seen = []

    def forward(self, td):
        noise = td.get("plan_noise")
        self.seen.append(noise.clone())
        return td.set("action_plan", noise.clone())


def loop(actor, n_envs, n_plans, reset_every=None):
    """Drives ``actor`` by hand: one plan per call (n_action_steps=1); env rows reset on a schedule."""
    td = TensorDict({"observation": torch.zeros(n_envs, 1, 3), "is_init": torch.ones(n_envs, 1, dtype=torch.bool),
                     "action_chunk": torch.zeros(n_envs, H, A), "chunk_step": torch.zeros(n_envs, dtype=torch.long),
                     "plan_noise": torch.zeros(n_envs, H, A)}, [n_envs])
    plans = []
    for k in range(n_plans):
        td = actor(td)
        plans.append(td["action_chunk"].clone())
        reset = torch.zeros(n_envs, 1, dtype=torch.bool) if reset_every is None else torch.full(
            (n_envs, 1), (k + 1) % reset_every == 0)
        td["is_init"] = reset
    return torch.stack(plans)  # [n_plans, n_envs, H, A]


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8])
def test_consecutive_plan_noise_is_ar1_with_unit_variance(rho):
    actor = ChunkedActor(NoiseAsPlan(), n_action_steps=1, horizon=H, action_dim=A, noise_persistence=rho)
    actor.manual_seed(0)
    plans = loop(actor, n_envs=4000, n_plans=4)
    x, y = plans[:-1].flatten(), plans[1:].flatten()
    assert abs(plans.var().item() - 1.0) < 0.02  # the AR(1) keeps each plan's noise standard normal
    assert abs(torch.corrcoef(torch.stack([x, y]))[0, 1].item() - rho) < 0.02
    lag2 = torch.corrcoef(torch.stack([plans[:-2].flatten(), plans[2:].flatten()]))[0, 1].item()
    assert abs(lag2 - rho ** 2) < 0.02


def test_full_persistence_holds_the_noise_until_a_reset():
    actor = ChunkedActor(NoiseAsPlan(), n_action_steps=1, horizon=H, action_dim=A, noise_persistence=1.0)
    actor.manual_seed(3)
    plans = loop(actor, n_envs=3, n_plans=6, reset_every=3)
    assert torch.equal(plans[0], plans[1]) and torch.equal(plans[1], plans[2])
    assert torch.equal(plans[3], plans[5])
    assert not torch.isclose(plans[2], plans[3]).any()  # the reset drew new noise
    assert not torch.isclose(plans[0][0], plans[0][1]).any()  # each env its own


def test_seeded_noise_repeats_and_bad_values_fail():
    def run():
        actor = ChunkedActor(NoiseAsPlan(), n_action_steps=1, horizon=H, action_dim=A, noise_persistence=0.5)
        actor.manual_seed(7)
        return loop(actor, n_envs=2, n_plans=3)

    assert torch.equal(run(), run())
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="noise_persistence must be in"):
            ChunkedActor(NoiseAsPlan(), n_action_steps=1, horizon=H, action_dim=A, noise_persistence=bad)
    actor = ChunkedActor(NoiseAsPlan(), n_action_steps=1, horizon=H, action_dim=A, noise_persistence=0.5)
    td = TensorDict({"observation": torch.zeros(1, 1, 3), "is_init": torch.ones(1, 1, dtype=torch.bool),
                     "action_chunk": torch.zeros(1, H, A), "chunk_step": torch.zeros(1, dtype=torch.long)}, [1])
    with pytest.raises(KeyError, match="append actor.primer"):
        actor(td)


def test_the_noise_travels_through_a_collector_rollout():
    """Through a real env and TorchRL collector: one noise per episode and env at rho = 1."""
    task = get_task("reach")
    planner = NoiseAsPlan()
    actor = ChunkedActor(planner, n_action_steps=2, horizon=H, action_dim=task.action_dim, noise_persistence=1.0)
    env = policy_env(task.make_env(3, seed=0), 1)
    evaluate(actor, env, max_steps=9, seed=0)
    plans = planner.seen[-5:]  # the rollout's plans at steps 0, 2, 4, 6, 8 (the collector may call once before)
    assert all(p.shape == (3, H, task.action_dim) for p in plans)
    assert all(torch.equal(p, plans[0]) for p in plans)  # every plan of the episodes: their first noise
    assert not torch.equal(plans[0][0], plans[0][1])


def test_sampler_starts_from_the_given_noise():
    schedule = NoiseSchedule(num_steps=20)
    model = lambda x, t: 0.3 * x  # noqa: E731  (any deterministic predictor)
    noise = torch.randn(2, H, A, generator=torch.Generator().manual_seed(0))
    kw = dict(shape=(2, H, A), nfe=4, sampler="ddim", clip=None)
    a = sample(model, schedule, noise=noise, generator=torch.Generator().manual_seed(1), **kw)
    b = sample(model, schedule, noise=noise, generator=torch.Generator().manual_seed(2), **kw)
    c = sample(model, schedule, generator=torch.Generator().manual_seed(0), **kw)
    assert torch.equal(a, b) and torch.allclose(a, c)  # the same as drawing that noise from the generator
    with pytest.raises(ValueError, match="noise has shape"):
        sample(model, schedule, noise=noise[:1], **kw)
