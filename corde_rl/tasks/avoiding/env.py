"""TorchRL env over the batched Avoiding task (batch_size [num_envs], partial resets)."""
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from corde_envs.avoiding import ACTION_LIMIT, MAX_STEPS, AvoidingTask


class AvoidingEnv(EnvBase):
    """D3IL-style Avoiding as a natively batched TorchRL env.

    Writes ``observation`` [N, 4] (previous desired xy, end-effector xy), ``reward`` (1 on
    success), ``done``/``terminated``/``truncated`` and per-step info: ``success``,
    ``collision``, ``action_clipped`` (the action exceeded ``action_limit`` and was clipped;
    ``clipped_count`` holds the running total) and ``mode`` (the 9-bit mode so far, -1
    while undetermined).

    Examples:
        >>> from torchrl.envs.utils import check_env_specs
        >>> env = AvoidingEnv(num_envs=4)
        >>> check_env_specs(env)
    """

    batch_locked = True

    def __init__(self, *, num_envs: int = 1, max_steps: int = MAX_STEPS, action_limit: float = ACTION_LIMIT,
                 start_noise: float = 0.0, device: str | torch.device = "cpu", seed: int | None = None):
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        self.task = AvoidingTask(num_envs, max_steps=max_steps, action_limit=action_limit,
                                 start_noise=start_noise, seed=seed)
        n = (num_envs,)
        flag = dict(shape=n + (1,), dtype=torch.bool, device=self.device)
        self.observation_spec = Composite(
            observation=Unbounded(n + (AvoidingTask.obs_dim,), dtype=torch.float32, device=self.device),
            success=Unbounded(**flag), collision=Unbounded(**flag), action_clipped=Unbounded(**flag),
            mode=Unbounded(n, dtype=torch.int64, device=self.device),
            shape=n, device=self.device,
        )
        self.action_spec = Bounded(-action_limit, action_limit, n + (AvoidingTask.action_dim,),
                                   dtype=torch.float32, device=self.device)
        self.reward_spec = Unbounded(n + (1,), dtype=torch.float32, device=self.device)
        self.done_spec = Composite(
            done=Unbounded(**flag), terminated=Unbounded(**flag), truncated=Unbounded(**flag),
            shape=n, device=self.device,
        )

    @property
    def clipped_count(self) -> int:
        return self.task.n_clipped

    def _tensor(self, array: np.ndarray, dtype=torch.float32) -> torch.Tensor:
        return torch.as_tensor(np.asarray(array), dtype=dtype, device=self.device)

    def _output(self, obs, success, collision, clipped, truncated) -> TensorDict:
        col = lambda a: self._tensor(a, torch.bool).unsqueeze(-1)  # noqa: E731
        terminated = success | collision
        return TensorDict({
            "observation": self._tensor(obs),
            "success": col(success), "collision": col(collision), "action_clipped": col(clipped),
            "mode": self._tensor(self.task.modes.modes(), torch.int64),
            "reward": self._tensor(success, torch.float32).unsqueeze(-1),
            "terminated": col(terminated), "truncated": col(truncated), "done": col(terminated | truncated),
        }, batch_size=self.batch_size, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.batch_size).cpu().numpy()
        obs = self.task.reset(mask)
        false = np.zeros(self.batch_size[0], dtype=bool)
        out = self._output(obs, false, false, false, false)
        out.exclude("reward", inplace=True)
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy()
        res = self.task.step(action)
        return self._output(res.observation, res.success, res.collision, res.clipped, res.truncated)

    def _set_seed(self, seed: int | None) -> None:
        self.task.seed(seed)
