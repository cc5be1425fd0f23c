"""VDD inference: one network call per chunk; the gate picks a component, its mean is the plan."""
import torch
from torch import nn

from corde_rl.data.normalizer import Normalizer
from corde_rl.modules.base import CoRDEModule
from corde_rl.nets.vdd import VDDNet
from corde_rl.nets.vdd_trunk import TrunkVDDNet
from corde_rl.policies.diffusion import DiffusionPolicy
from corde_rl.utils.registry import register_kind


@register_kind("vdd")
class VDDPolicy(nn.Module):
    """Raw observation history -> raw action chunk, with the teacher's normalisers.

    ``gate="sample"`` draws the component from q(z|s) (keeps the modes), ``"argmax"`` takes the likeliest.
    The diffusion-sampling arguments of ``sample_chunk`` are accepted and ignored (no denoising here).
    ``teacher`` (a ``DiffusionPolicy``'s hparams) puts the mixture on that teacher's trunk
    (``TrunkVDDNet``: LoRA experts and a router, as CoRDE); without it VDD has its own ``VDDNet``.
    """

    GATES = ("sample", "argmax")
    BACKBONES = ("own", "trunk")

    def __init__(self, net: dict, n_action_steps: int, *, gate: str = "sample", clip_sample: float = 1.0,
                 teacher: dict | None = None, trunk: nn.Module | None = None):
        super().__init__()
        if gate not in self.GATES:
            raise ValueError(f"gate must be one of {self.GATES}, got '{gate}'")
        if teacher is None:
            self.net = VDDNet(**net)
        else:  # ``trunk``: the trained denoiser to copy (else an untrained one, for loading a checkpoint)
            shape = DiffusionPolicy(**teacher)
            self.net = TrunkVDDNet(shape.denoiser if trunk is None else trunk, shape.schedule,
                                   prediction_type=shape.prediction_type, **net)
        self.hparams = dict(net=dict(net), n_action_steps=n_action_steps, gate=gate, clip_sample=clip_sample)
        if teacher is not None:
            self.hparams["teacher"] = dict(teacher)
        self.obs_dim, self.action_dim = net["obs_dim"], net["action_dim"]
        self.horizon, self.n_obs_steps, self.n_action_steps = net["horizon"], net["n_obs_steps"], n_action_steps
        if not 1 <= n_action_steps <= self.horizon:
            raise ValueError(f"n_action_steps must be in [1, horizon={self.horizon}], got {n_action_steps}")
        self.gate, self.clip_sample = gate, clip_sample
        self.obs_normalizer = Normalizer(self.obs_dim)
        self.action_normalizer = Normalizer(self.action_dim)

    @classmethod
    def from_teacher(cls, teacher, gate: str = "sample", backbone: str = "own", **net) -> "VDDPolicy":
        """VDD for ``teacher``'s task and normalisers; ``backbone="trunk"``: on a copy of its frozen trunk."""
        if backbone not in cls.BACKBONES:
            raise ValueError(f"backbone must be one of {cls.BACKBONES}, got '{backbone}'")
        on_trunk = dict(teacher=teacher.hparams, trunk=teacher.denoiser) if backbone == "trunk" else {}
        policy = cls(dict(obs_dim=teacher.obs_dim, n_obs_steps=teacher.n_obs_steps, horizon=teacher.horizon,
                          action_dim=teacher.action_dim, **net), teacher.n_action_steps, gate=gate,
                     clip_sample=teacher.clip_sample, **on_trunk)
        policy.obs_normalizer.load_state_dict(teacher.obs_normalizer.state_dict())
        policy.action_normalizer.load_state_dict(teacher.action_normalizer.state_dict())
        return policy

    @property
    def params_trainable(self) -> int:
        return sum(p.numel() for p in self.net.parameters() if p.requires_grad)

    @torch.no_grad()
    def route(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw history -> (the gate's likeliest component [B, 1], weight 1): with ``gate="sample"`` the
        component a plan uses is a draw from the gate, so this is its mode, for routing diagnostics."""
        log_gate = self.net.log_gate(self.obs_normalizer.normalize(observation))
        index = log_gate.argmax(-1, keepdim=True)
        return index, torch.ones_like(index, dtype=log_gate.dtype)

    @torch.no_grad()
    def sample_chunk(self, observation: torch.Tensor, *, nfe=None, sampler=None,
                     generator: torch.Generator | None = None, warm_chunk=None, warm_start=None,
                     fresh_start=None, noise=None) -> torch.Tensor:
        if observation.dim() != 3 or tuple(observation.shape[1:]) != (self.n_obs_steps, self.obs_dim):
            raise ValueError(f"observation has shape {list(observation.shape)}, "
                             f"expected [B, {self.n_obs_steps}, {self.obs_dim}]")
        obs = self.obs_normalizer.normalize(observation)
        log_gate = self.net.log_gate(obs)
        if self.gate == "sample":
            index = torch.multinomial(log_gate.exp(), 1, generator=generator)
        else:
            index = log_gate.argmax(-1, keepdim=True)
        chunk = self.net.component_mean(obs, index[:, 0])
        return self.action_normalizer.unnormalize(chunk.clamp(-self.clip_sample, self.clip_sample))

    def make_planner(self, *, nfe=None, sampler: str = "ancestral", fresh_start=None, warm_start=None, refine_start=None,
                     fresh_nfe=None):
        """observation -> action_plan (one call; the diffusion settings, refine_start and fresh_nfe too, are accepted
        and unused)."""
        from corde_rl.modules.inference import ChunkSampler

        return ChunkSampler(self, nfe=nfe, sampler=sampler, fresh_start=fresh_start, warm_start=warm_start)


class VDDHead(CoRDEModule):
    """obs_norm -> vdd_mean [B, K, H, A], vdd_std [B, K, H, A], vdd_log_gate [B, K]."""

    def __init__(self, net: nn.Module, in_keys=("obs_norm",), out_keys=("vdd_mean", "vdd_std", "vdd_log_gate")):
        super().__init__(net, in_keys=list(in_keys), out_keys=list(out_keys))
