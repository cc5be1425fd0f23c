from corde_rl.objectives.diffusion import DiffusionLoss

__all__ = ["DiffusionLoss"]
