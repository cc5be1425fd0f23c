"""Env transforms: observation history, normalisation from a fitted normaliser."""
import torch
from torchrl.data import Unbounded
from torchrl.envs import CatFrames, Compose, InitTracker, ObservationNorm, Transform, TransformedEnv, UnsqueezeTransform

from corde_rl.data.normalizer import Normalizer


def observation_history(n_obs_steps: int, key: str = "observation") -> Compose:
    """Turns ``key`` [N, D] into its last ``n_obs_steps`` values [N, n_obs_steps, D].

    At a reset the history is filled with the first observation, which is how the replay
    buffer pads windows at episode starts.
    """
    return Compose(
        UnsqueezeTransform(dim=-2, in_keys=[key], out_keys=[key]),
        CatFrames(N=n_obs_steps, dim=-2, in_keys=[key], out_keys=[key], padding="same"),
    )


def normalization(obs_normalizer: Normalizer, action_normalizer: Normalizer,
                  obs_key: str = "observation", action_key: str = "action") -> Compose:
    """Normalises observations on the way out and un-normalises actions on the way in.

    For policies that work in normalised space and carry no normaliser of their own
    (corde_rl's actors normalise inside, so they do not need this).
    """
    obs_loc, obs_scale = obs_normalizer.loc_scale()
    act_loc, act_scale = action_normalizer.loc_scale()
    return Compose(
        ObservationNorm(loc=obs_loc, scale=obs_scale, in_keys=[obs_key], standard_normal=True),
        ObservationNorm(loc=act_loc, scale=act_scale, in_keys=[], in_keys_inv=[action_key],
                        standard_normal=True),
    )


def policy_env(env, n_obs_steps: int, key: str = "observation") -> TransformedEnv:
    """Any env as corde_rl's policies see it: NaN guards (``SimulatorGuard``), an ``is_init`` flag and the
    observation history [N, n_obs_steps, D] (append an actor's ``primer()`` too, or let ``evaluate`` do it)."""
    return TransformedEnv(env, Compose(SimulatorGuard(key), InitTracker(), observation_history(n_obs_steps, key)))


class NonFiniteAction(ValueError):
    """A policy sent a NaN or infinite action into the simulator."""


class SimulatorGuard(Transform):
    """Guards the simulator both ways.

    - An action with a NaN or infinite entry stops the run with ``NonFiniteAction`` naming the step of the
      episode and the env rows: a policy bug, never something to simulate.
    - An observation with a NaN or infinite entry (an unstable simulation) ends that env's episode as
      truncated and flags it in ``sim_unstable`` [N, 1] (evaluation counts it as ``sim_unstable_rate``);
      the bad entries are replaced by the env's previous observation, so the other envs go on.
    """

    KEY = "sim_unstable"

    def __init__(self, obs_key: str = "observation", action_key: str = "action"):
        super().__init__(in_keys=[], out_keys=[self.KEY], in_keys_inv=[])
        self.obs_key, self.action_key = obs_key, action_key
        self._steps = self._last = None

    def _inv_call(self, tensordict):
        action = tensordict.get(self.action_key, None)
        if action is not None and not bool(torch.isfinite(action).all()):
            rows = torch.nonzero(~torch.isfinite(action).reshape(action.shape[0], -1).all(-1)).flatten().tolist()
            steps = [] if self._steps is None else self._steps[rows].tolist()
            raise NonFiniteAction(f"the policy's action is NaN/inf in env rows {rows[:8]} at episode steps "
                                  f"{steps[:8]}: nothing was sent to the simulator")
        return tensordict

    def _reset(self, tensordict, tensordict_reset):
        obs = tensordict_reset.get(self.obs_key)
        n = obs.shape[0]
        if self._steps is None or self._steps.shape[0] != n:
            self._steps, self._last = torch.zeros(n, dtype=torch.long), obs.clone()
        mask = None if tensordict is None else tensordict.get("_reset", None)
        rows = slice(None) if mask is None else mask.reshape(n).cpu()
        self._steps[rows] = 0
        self._last[rows] = obs[rows]
        return tensordict_reset.set(self.KEY, torch.zeros((n, 1), dtype=torch.bool, device=obs.device))

    def _step(self, tensordict, next_tensordict):
        obs = next_tensordict.get(self.obs_key)
        bad = ~torch.isfinite(obs).reshape(obs.shape[0], -1).all(-1)
        if self._steps is not None:
            self._steps += 1
        if bool(bad.any()):
            obs = torch.where(bad.reshape(-1, *[1] * (obs.dim() - 1)), self._last.to(obs.device), obs)
            next_tensordict.set(self.obs_key, obs)
            for key in ("truncated", "done"):
                if key in next_tensordict.keys():
                    next_tensordict.set(key, next_tensordict.get(key) | bad.reshape(-1, 1))
        self._last = obs.detach().clone()
        return next_tensordict.set(self.KEY, bad.reshape(-1, 1))

    def transform_observation_spec(self, observation_spec):
        shape = (*self.parent.batch_size, 1)
        observation_spec[self.KEY] = Unbounded(shape, dtype=torch.bool, device=observation_spec.device)
        return observation_spec


class FirstEpisodeDone(Transform):
    """Writes ``first_episode_done`` [N, 1]: whether each env's first episode has ended (kept through
    the collector's partial resets; a full reset clears it). An evaluation actor can skip those envs."""

    KEY = "first_episode_done"

    def __init__(self):
        super().__init__(in_keys=[], out_keys=[self.KEY])
        self._state = None

    def _flag(self, like: torch.Tensor) -> torch.Tensor:
        if self._state is None or self._state.shape != like.shape:
            self._state = torch.zeros(like.shape, dtype=torch.bool, device=like.device)
        return self._state

    def _reset(self, tensordict, tensordict_reset):
        done = tensordict_reset.get("done")
        partial = tensordict is not None and "_reset" in tensordict.keys()
        state = self._flag(done)
        if not partial:
            state.zero_()
        return tensordict_reset.set(self.KEY, state.clone())

    def _step(self, tensordict, next_tensordict):
        state = self._flag(next_tensordict.get("done"))
        state |= next_tensordict.get("done").to(torch.bool)
        return next_tensordict.set(self.KEY, state.clone())

    def transform_observation_spec(self, observation_spec):
        shape = (*self.parent.batch_size, 1)
        observation_spec[self.KEY] = Unbounded(shape, dtype=torch.bool, device=observation_spec.device)
        return observation_spec
