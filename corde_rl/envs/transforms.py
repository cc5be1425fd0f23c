"""Env transforms: observation history, normalisation from a fitted normaliser."""
from torchrl.envs import CatFrames, Compose, InitTracker, ObservationNorm, TransformedEnv, UnsqueezeTransform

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
