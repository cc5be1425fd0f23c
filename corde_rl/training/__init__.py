"""Training loops (sample, loss, step, hooks, log): teacher, CoRDE, VDD."""
from corde_rl.training.corde import train_corde
from corde_rl.training.teacher import train_diffusion_policy
from corde_rl.training.vdd import train_vdd

__all__ = ["train_corde", "train_diffusion_policy", "train_vdd"]
