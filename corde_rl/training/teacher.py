"""The diffusion-policy teacher's objective on the training loop."""
from corde_rl.objectives.diffusion import DiffusionLoss
from corde_rl.policies.diffusion import DiffusionPolicy
from corde_rl.training.loop import CheckpointSpec, OptimSpec, TrainingLoop


def train_diffusion_policy(policy: DiffusionPolicy, buffer, *, steps: int, lr: float = 1e-3,
                           weight_decay: float = 1e-4, warmup: int = 200, ema_decay: float = 0.999,
                           grad_clip: float = 1.0, logger=None, log_every: int = 100, device="cpu",
                           progress: bool = True, checkpoint: CheckpointSpec | None = None,
                           hooks=()) -> DiffusionPolicy:
    """Trains ``policy`` in place (AdamW, warm-up then cosine, clipped gradients) and returns its EMA copy
    (the one to evaluate and save). ``checkpoint``: periodic training state and ``resume``; ``hooks``:
    ``hook(scalars, step)`` after each step."""
    loss_module = DiffusionLoss(policy).to(device)
    loop = TrainingLoop("teacher", steps=steps, modules={"policy": policy},
                        optimizers={"main": OptimSpec(policy.parameters(), lr=lr, kind="adamw",
                                                      weight_decay=weight_decay, schedule="warmup_cosine",
                                                      warmup=warmup, grad_clip=grad_clip)},
                        ema={"policy": (policy, ema_decay)}, hooks=hooks, logger=logger, log_every=log_every,
                        checkpoint=checkpoint, progress=progress)

    def update(step: int) -> dict:
        loss = loss_module(buffer.sample().to(device))["loss_diffusion"]
        grad_norm = loop.step("main", loss)
        return {"loss_diffusion": loss.detach(), "grad_norm": grad_norm.detach()}

    loop.run(update)
    return loop.ema["policy"].model
