"""Pipeline steps around the teacher: input normalisation, forward noising, the frozen teacher."""
import torch
from tensordict.nn import TensorDictModule
from torch import nn

from corde_rl.policies.diffusion import DiffusionPolicy


class _Normalise(nn.Module):
    def __init__(self, policy: DiffusionPolicy):
        super().__init__()
        self.policy = policy

    def forward(self, observation, action):
        self.policy.check_observation(observation)
        return self.policy.obs_normalizer.normalize(observation), self.policy.action_normalizer.normalize(action)


class PolicyInputs(TensorDictModule):
    """Raw observation / action chunk -> obs_norm, action_norm with the teacher's normalisers."""

    def __init__(self, policy: DiffusionPolicy, in_keys=("observation", "action"), out_keys=("obs_norm", "action_norm")):
        super().__init__(_Normalise(policy), in_keys=list(in_keys), out_keys=list(out_keys))


class _Noising(nn.Module):
    def __init__(self, policy: DiffusionPolicy, t_range: tuple[int, int] | None = None):
        super().__init__()
        self.schedule = policy.schedule
        low, high = t_range or (0, policy.schedule.num_steps)
        if not 0 <= low < high <= policy.schedule.num_steps:
            raise ValueError(f"t_range must satisfy 0 <= low < high <= {policy.schedule.num_steps}, got {t_range}")
        self.low, self.high = low, high

    def forward(self, action):
        t = torch.randint(self.low, self.high, action.shape[:1], device=action.device)
        noise = torch.randn_like(action)
        return t, noise, self.schedule.add_noise(action, noise, t)


class NoisingStep(TensorDictModule):
    """action_norm -> timestep [B], noise, noisy_action (t uniform in ``t_range``)."""

    def __init__(self, policy: DiffusionPolicy, t_range=None, in_keys=("action_norm",),
                 out_keys=("timestep", "noise", "noisy_action")):
        super().__init__(_Noising(policy, t_range), in_keys=list(in_keys), out_keys=list(out_keys))


class _FrozenTeacher(nn.Module):
    def __init__(self, policy: DiffusionPolicy):
        super().__init__()
        self.policy = policy.eval().requires_grad_(False)

    def train(self, mode: bool = True):
        return super().train(False)

    def forward(self, noisy_action, observation, timestep):
        with torch.no_grad():
            return self.policy(noisy_action, observation, timestep)


class TeacherEps(TensorDictModule):
    """noisy_action, obs_norm, timestep -> teacher_eps (frozen, no gradient)."""

    def __init__(self, policy: DiffusionPolicy, in_keys=("noisy_action", "obs_norm", "timestep"),
                 out_keys=("teacher_eps",)):
        super().__init__(_FrozenTeacher(policy), in_keys=list(in_keys), out_keys=list(out_keys))
