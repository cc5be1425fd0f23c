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
    """Any env as corde_rl's policies see it: an ``is_init`` flag and the observation history
    [N, n_obs_steps, D] (append an actor's ``primer()`` too, or let ``evaluate`` do it)."""
    return TransformedEnv(env, Compose(InitTracker(), observation_history(n_obs_steps, key)))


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
