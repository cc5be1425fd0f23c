"""TensorDict wrappers for the router, the evidence scorer and the posterior fuser."""
import torch
from torch import nn

from corde_rl.corde.evidence import log_evidence
from corde_rl.corde.posterior import fuse_posterior
from corde_rl.modules.base import CoRDEModule
from corde_rl.nets.router import RouterNet


class _RouterHead(nn.Module):
    def __init__(self, net: nn.Module, encode=None):
        super().__init__()
        self.net, self.encode = net, encode

    def forward(self, observation: torch.Tensor):
        features = self.encode(observation) if self.encode is not None else observation
        logits = self.net(features)
        return logits, torch.softmax(logits, -1)


class Router(CoRDEModule):
    """obs_norm -> router_logits [B, K], router_probs [B, K]. ``encode`` maps the input to the
    features the net reads (e.g. an image encoder)."""

    def __init__(self, net: RouterNet, encode=None, in_keys=("obs_norm",),
                 out_keys=("router_logits", "router_probs")):
        super().__init__(_RouterHead(net, encode), in_keys=list(in_keys), out_keys=list(out_keys))


class EvidenceNet(nn.Module):
    """``schedule`` given: errors in score units (the paper's), which also reads the timestep."""

    def __init__(self, temperature: float = 0.1, relative: bool = False, schedule=None):
        super().__init__()
        if temperature <= 0:
            raise ValueError(f"the evidence temperature must be > 0, got {temperature}")
        if relative and schedule is not None:
            raise ValueError("relative evidence is scale-free: score units (a schedule) would change nothing")
        self.temperature, self.relative, self.schedule = temperature, relative, schedule

    def forward(self, teacher_eps, expert_eps, router_probs, timestep=None):
        noise_var = None if self.schedule is None else 1 - self.schedule.alpha_bar(timestep)
        return log_evidence(teacher_eps.detach(), expert_eps.detach(), router_probs=router_probs.detach(),
                            temperature=self.temperature, relative=self.relative, noise_var=noise_var)


class EvidenceScorer(CoRDEModule):
    """teacher_eps, expert_eps, router_probs (, timestep in score units) -> log_evidence [B, K]
    (normalised, no gradient). ``score_schedule``: the noise schedule, for the paper's score units."""

    def __init__(self, temperature: float = 0.1, relative: bool = False, *, score_schedule=None,
                 in_keys=("teacher_eps", "expert_eps", "router_probs"), out_keys=("log_evidence",)):
        keys = list(in_keys) + (["timestep"] if score_schedule is not None else [])
        super().__init__(EvidenceNet(temperature, relative, score_schedule), in_keys=keys, out_keys=list(out_keys))


class PosteriorNet(nn.Module):
    """q* from the closed form with λ(o) = λ_max γ(o) (``lambda_mode="confidence"``, the paper's) or
    λ = λ_max everywhere (``"fixed"``, the ablation)."""

    LAMBDA_MODES = ("confidence", "fixed")

    def __init__(self, lambda_max: float = 4.0, lambda_mode: str = "confidence"):
        super().__init__()
        if lambda_max < 0:
            raise ValueError(f"lambda_max must be >= 0, got {lambda_max}")
        if lambda_mode not in self.LAMBDA_MODES:
            raise ValueError(f"lambda_mode must be one of {self.LAMBDA_MODES}, got '{lambda_mode}'")
        self.lambda_max, self.lambda_mode = lambda_max, lambda_mode

    def forward(self, log_evidence, struct_prior, concept_confidence):
        scale = concept_confidence if self.lambda_mode == "confidence" else torch.ones_like(concept_confidence)
        lam = self.lambda_max * scale
        log_prior = torch.log(struct_prior.clamp_min(0))
        return fuse_posterior(log_evidence, log_prior, lam).exp(), lam


class PosteriorFuser(CoRDEModule):
    """log_evidence, struct_prior, concept_confidence -> responsibility [B, K], guidance_lambda [B]."""

    def __init__(self, lambda_max: float = 4.0, lambda_mode: str = "confidence",
                 in_keys=("log_evidence", "struct_prior", "concept_confidence"),
                 out_keys=("responsibility", "guidance_lambda")):
        super().__init__(PosteriorNet(lambda_max, lambda_mode), in_keys=list(in_keys), out_keys=list(out_keys))
