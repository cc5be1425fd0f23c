"""A tiny teacher or CoRDE training on synthetic episodes, run in its own process by the loop's tests:
``python runner.py KIND OUT --steps N [--every E] [--resume] [--kill-at S] [--batch B]`` (under torchrun:
data parallel). Rank 0 writes the trained weights to OUT."""
import argparse
import os
import signal

import torch
from tensordict import TensorDict
from torch import nn

from corde_rl.data.replay import make_replay_buffer
from corde_rl.modules.concept_prior import ConceptPriorNet
from corde_rl.modules.mapping_step import MappingUpdate
from corde_rl.modules.pipeline import make_corde_pipeline
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.nets.router import RouterNet
from corde_rl.objectives.corde import CoRDELoss
from corde_rl.policies import DiffusionPolicy
from corde_rl.policies.corde import CoRDEPolicy
from corde_rl.training import train_corde, train_diffusion_policy
from corde_rl.training.loop import CheckpointSpec
from corde_rl.utils import distributed, seed_everything


class LinearConcepts(nn.Module):
    n_concepts = 3

    def __init__(self):
        super().__init__()
        self.proj = nn.Linear(8, 3)

    def forward(self, observation):
        return torch.softmax(3 * self.proj(observation.flatten(-2)), -1)


def episodes(n: int = 12, length: int = 20) -> TensorDict:
    g = torch.Generator().manual_seed(1)
    obs = torch.cumsum(0.1 * torch.randn(n, length, 4, generator=g), 1)
    action = torch.tanh(obs[..., :2] + 0.1 * torch.randn(n, length, 2, generator=g))
    return TensorDict({"observation": obs.reshape(-1, 4), "action": action.reshape(-1, 2),
                       "episode": torch.arange(n).repeat_interleave(length),
                       "step": torch.arange(length).repeat(n)}, [n * length])


def teacher_net() -> DiffusionPolicy:
    return DiffusionPolicy(obs_dim=4, action_dim=2, horizon=8, n_obs_steps=2, n_action_steps=4,
                           num_diffusion_steps=16,
                           denoiser={"kind": "transformer", "d_model": 32, "n_layers": 1, "n_heads": 2})


def killer(step_to_die: int):
    def hook(_, step):
        if step == step_to_die:
            os.kill(os.getpid(), signal.SIGKILL)
    return hook


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("kind", choices=("teacher", "corde"))
    p.add_argument("out")
    p.add_argument("--steps", type=int, default=12)
    p.add_argument("--every", type=int, default=0)
    p.add_argument("--state", default=None)
    p.add_argument("--resume", action="store_true")
    p.add_argument("--kill-at", type=int, default=None)
    p.add_argument("--batch", type=int, default=16)
    a = p.parse_args()
    torch.set_num_threads(1)
    strategy = distributed.init_distributed("cpu")
    seed_everything(0)
    data = episodes()
    buffer = make_replay_buffer(data, n_obs_steps=2, horizon=8, batch_size=a.batch // strategy.world_size)
    teacher = teacher_net()
    teacher.set_normalizers(data["observation"], data["action"])
    spec = None if a.state is None else CheckpointSpec(a.state, every=a.every, resume=a.resume,
                                                       config={"kind": a.kind, "batch": a.batch})
    hooks = [] if a.kill_at is None else [killer(a.kill_at)]
    if a.kind == "teacher":
        ema = train_diffusion_policy(teacher, buffer, steps=a.steps, warmup=2, ema_decay=0.9, log_every=1,
                                     progress=False, checkpoint=spec, hooks=hooks)
        weights = {"policy": teacher.state_dict(), "ema": ema.state_dict()}
    else:
        prior = ConceptPriorNet(LinearConcepts(), n_concepts=3, n_experts=4, init_noise=0.5,
                                generator=torch.Generator().manual_seed(0))
        experts = LoRAExperts(teacher.denoiser, n_experts=4, rank=2, init_b_std=0.02)
        router = RouterNet(obs_dim=4, n_obs_steps=2, n_experts=4, hidden=16)
        policy = CoRDEPolicy(teacher=teacher, experts=experts, concept_prior=prior, router=router)
        pipeline = make_corde_pipeline(policy, lambda_max=2.0, fresh_start=0.8, fresh_fraction=0.5)
        start = {"mapping": prior.mapping.clone()}
        hooks = [MappingUpdate(prior, alpha=0.1, eta=0.5)] + hooks
        train_corde(pipeline, CoRDELoss(), policy=policy, buffer=buffer, steps=a.steps, lr_experts=3e-3,
                    hooks=hooks, log_every=1, progress=False, checkpoint=spec)
        weights = {"policy": policy.state_dict(), "start": start}
    if strategy.is_main:
        torch.save(weights, a.out)


if __name__ == "__main__":
    main()
