"""DDPM training loss for a DiffusionPolicy (the teacher)."""
from dataclasses import dataclass

import torch  # noqa: F401  (the docstring example)
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch
from torchrl.objectives import LossModule

from corde_rl.policies.diffusion import DiffusionPolicy
from corde_rl.utils.distributed import randint_rows, randn_rows_like


class DiffusionLoss(LossModule):
    """Denoising score matching on normalised action chunks.

    Reads the raw ``observation`` [B, n_obs, O] and ``action`` [B, H, A] of a replay-buffer
    sample, normalises them with the policy's normalisers, noises the chunk at a uniform
    random step and regresses the policy's prediction (noise or clean chunk) on its target.

    Examples:
        >>> policy = DiffusionPolicy(obs_dim=4, action_dim=2, horizon=4, n_obs_steps=2, n_action_steps=2)
        >>> loss = DiffusionLoss(policy)
        >>> td = TensorDict({"observation": torch.randn(8, 2, 4), "action": torch.randn(8, 4, 2)}, [8])
        >>> loss(td)["loss_diffusion"].shape
        torch.Size([])
    """

    @dataclass
    class _AcceptedKeys:
        observation: str = "observation"
        action: str = "action"
        action_is_pad: str = "action_is_pad"

    default_keys = _AcceptedKeys
    out_keys = ["loss_diffusion"]

    def __init__(self, policy: DiffusionPolicy, mask_padding: bool = False):
        super().__init__()
        self.policy = policy
        self.mask_padding = mask_padding

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    @property
    def in_keys(self):
        return [self.tensor_keys.observation, self.tensor_keys.action]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        policy = self.policy
        obs = tensordict.get(self.tensor_keys.observation)
        action = tensordict.get(self.tensor_keys.action)
        policy.check_observation(obs)
        if tuple(action.shape[-2:]) != (policy.horizon, policy.action_dim):
            raise ValueError(f"key '{self.tensor_keys.action}' has shape {list(action.shape)}, "
                             f"expected [B, {policy.horizon}, {policy.action_dim}]")
        obs = policy.obs_normalizer.normalize(obs)
        x0 = policy.action_normalizer.normalize(action)
        noise = randn_rows_like(x0)  # this rank's rows of the global batch's draws (one process: all)
        t = randint_rows(0, policy.schedule.num_steps, n=x0.shape[0], device=x0.device)
        pred = policy(policy.schedule.add_noise(x0, noise, t), obs, t)
        target = noise if policy.prediction_type == "epsilon" else x0
        err = (pred - target).pow(2).mean(-1)
        if self.mask_padding and self.tensor_keys.action_is_pad in tensordict.keys():
            keep = (~tensordict.get(self.tensor_keys.action_is_pad)).float()
            loss = (err * keep).sum() / keep.sum().clamp_min(1)
        else:
            loss = err.mean()
        return TensorDict({"loss_diffusion": loss}, batch_size=[])
