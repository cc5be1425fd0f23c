"""A TensorDict actor that executes action chunks open-loop and replans per env.

The current plan (the whole predicted chunk) and the position in it travel in the
tensordict (``action_chunk``, ``chunk_step``), kept across steps by the actor's ``primer``
(a ``TensorDictPrimer`` to append to the env), so the actor itself is stateless and works in
any TorchRL collector. An env replans when it has executed ``n_action_steps`` of its plan or
was just reset (``is_init``, from an ``InitTracker``). The plan comes from ``planner``, any
TensorDict module reading ``observation`` (and ``warm_chunk``) and writing ``action_plan``.
With ``warm_start`` set, a due replan passes the unexecuted rest of its plan (shifted to the
front, padded with its last action) as ``warm_chunk``; the planner's samplers noise it to the
fraction ``warm_start`` of the schedule (one setting, kept in step by this actor).
With ``noise_persistence`` rho in [0, 1] each env's plan noise is kept in the tensordict
(``plan_noise``, by the primer) as an AR(1) process: drawn at reset, then
``rho * previous + sqrt(1 - rho^2) * fresh`` at each replan (rho = 1: one noise per episode).
Every plan still starts from standard normal noise and no previous plan is used, but a
deterministic sampler maps correlated noise at nearby observations to nearby plans, so
consecutive chunks keep one mode for about 1 / (1 - rho) plans.
"""
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Unbounded
from torchrl.envs import TensorDictPrimer

from corde_rl.diffusion import shift_plan
from corde_rl.modules.inference import check_fraction
from corde_rl.utils.generator import SeededGenerator


def chunk_primer(horizon: int, action_dim: int, device="cpu", hold_noise: bool = False) -> TensorDictPrimer:
    """The actor's state: the plan, the position in it, and (``hold_noise``) the plan noise."""
    held = {"plan_noise": Unbounded((horizon, action_dim), device=device)} if hold_noise else {}
    return TensorDictPrimer(
        action_chunk=Unbounded((horizon, action_dim), device=device),
        chunk_step=Unbounded((), dtype=torch.int64, device=device),
        **held,
        default_value=0,
        expand_specs=True,
    )


class ChunkedActor(TensorDictModuleBase):
    """Executes ``planner``'s chunks: ``n_action_steps`` actions per plan, then a new plan."""

    def __init__(self, planner: TensorDictModuleBase, *, n_action_steps: int, horizon: int, action_dim: int,
                 warm_start: float | None = None, noise_persistence: float | None = None, observation_key="observation",
                 action_key="action", plan_key="action_plan"):
        super().__init__()
        if not 1 <= n_action_steps <= horizon:
            raise ValueError(f"n_action_steps must be in [1, horizon={horizon}], got {n_action_steps}")
        self.planner, self.n_action_steps = planner, int(n_action_steps)
        self.horizon, self.action_dim = int(horizon), int(action_dim)
        self.observation_key, self.action_key, self.plan_key = observation_key, action_key, plan_key
        if noise_persistence is not None and not 0.0 <= float(noise_persistence) <= 1.0:
            raise ValueError(f"noise_persistence must be in [0, 1] or None, got {noise_persistence}")
        self.noise_persistence = None if noise_persistence is None else float(noise_persistence)
        held = ["plan_noise"] if self.hold_noise else []
        self.in_keys = [observation_key, "is_init", "action_chunk", "chunk_step"] + held
        self.out_keys = [action_key, "action_chunk", "chunk_step"] + held
        self.warm_start = warm_start
        self._noise_generator = SeededGenerator()
        self.on_replan = None  # on_replan(observation, previous plan) at every warm replan (e.g. to record them)

    @property
    def hold_noise(self) -> bool:
        return self.noise_persistence is not None

    def _samplers(self):
        return [m for m in self.planner.modules() if hasattr(m, "manual_seed") and hasattr(m, "warm_start")]

    @property
    def warm_start(self) -> float | None:
        return self._warm_start

    @warm_start.setter
    def warm_start(self, value: float | None) -> None:
        self._warm_start = check_fraction(value, "warm_start")
        for sampler in self._samplers():
            sampler.warm_start = self._warm_start

    def manual_seed(self, seed: int | None) -> None:
        """Seeds every sampler in the planner (the noise of each plan)."""
        for sampler in self._samplers():
            sampler.manual_seed(seed)
        self._noise_generator.manual_seed(None if seed is None else seed + 1)

    def primer(self, device=None) -> TensorDictPrimer:
        """The transform that gives the env this actor's ``action_chunk`` / ``chunk_step`` state."""
        return chunk_primer(self.horizon, self.action_dim, device=device or "cpu", hold_noise=self.hold_noise)

    def _replan(self, obs, chunk, rows, warm: bool, noise=None) -> None:
        if not rows.any():
            return
        if warm and self.on_replan is not None:
            self.on_replan(obs[rows], chunk[rows])
        warm_chunk = shift_plan(chunk[rows], self.n_action_steps) if warm else None
        plan = getattr(self.planner, "plan", None)  # a planner on plain tensors: no TensorDict per replan
        if plan is not None:
            chunk[rows] = plan(obs[rows], warm_chunk, None if noise is None else noise[rows]).to(chunk)
            return
        td = TensorDict({self.observation_key: obs[rows]}, batch_size=[int(rows.sum())])
        if noise is not None:
            td.set("plan_noise", noise[rows])
        if warm_chunk is not None:
            td.set("warm_chunk", warm_chunk)
        chunk[rows] = self.planner(td).get(self.plan_key).to(chunk)

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        chunk = td.get("action_chunk").clone()
        step = td.get("chunk_step").clone()
        obs = td.get(self.observation_key)
        fresh = td.get("is_init").reshape(step.shape)
        due = ~fresh & (step >= self.n_action_steps)
        retired = td.get("first_episode_done", None)  # an evaluation's envs whose scored episode has ended
        if retired is not None:  # they replay their last plan, unscored, and cost nothing
            retired = retired.reshape(step.shape)
            step[retired & (fresh | due)] = 0
            fresh, due = fresh & ~retired, due & ~retired
        noise = self._plan_noise(td, fresh, due) if self.hold_noise else None
        self._replan(obs, chunk, fresh, warm=False, noise=noise)
        self._replan(obs, chunk, due, warm=self.warm_start is not None, noise=noise)
        step[fresh | due] = 0
        rows = torch.arange(step.numel(), device=step.device)
        td.set(self.action_key, chunk[rows, step])
        td.set("action_chunk", chunk)
        td.set("chunk_step", step + 1)
        if noise is not None:
            td.set("plan_noise", noise)
        return td

    def _plan_noise(self, td: TensorDictBase, fresh: torch.Tensor, due: torch.Tensor) -> torch.Tensor:
        """The AR(1) plan noise: drawn anew for just-reset envs, moved one step for envs due to replan."""
        noise = td.get("plan_noise", None)
        if noise is None:
            raise KeyError("noise_persistence needs 'plan_noise' in the tensordict: append actor.primer() to the env")
        noise, rho = noise.clone(), self.noise_persistence
        for rows, keep in ((fresh, 0.0), (due, rho)):
            if rows.any() and keep < 1.0:
                draw = torch.randn((int(rows.sum()), self.horizon, self.action_dim), device=noise.device,
                                   generator=self._noise_generator.get(noise.device)).to(noise)
                noise[rows] = keep * noise[rows] + (1.0 - keep ** 2) ** 0.5 * draw
        return noise
