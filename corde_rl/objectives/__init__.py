"""LossModules: the teacher's diffusion loss, CoRDE's M-step losses, VDD's losses."""
from corde_rl.objectives.corde import CoRDELoss
from corde_rl.objectives.corde_energy import CoRDEEnergyLoss
from corde_rl.objectives.diffusion import DiffusionLoss
from corde_rl.objectives.vdd import VDDLoss

__all__ = ["CoRDEEnergyLoss", "CoRDELoss", "DiffusionLoss", "VDDLoss"]
