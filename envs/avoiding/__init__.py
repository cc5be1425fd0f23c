"""D3IL-style Avoiding task: a planar rod passes three layers of cylinders to a finish line."""
from corde_envs.avoiding.geometry import (
    ACTION_LIMIT, FINISH_Y, MAX_STEPS, N_MODES, OBSTACLES, ROD_RADIUS, START_XY,
)
from corde_envs.avoiding.modes import mode_index, mode_layers, mode_of_path, ModeTracker
from corde_envs.avoiding.task import AvoidingTask
from corde_envs.avoiding.demonstrator import AvoidingDemonstrator, DemoConfig

__all__ = [
    "ACTION_LIMIT", "FINISH_Y", "MAX_STEPS", "N_MODES", "OBSTACLES", "ROD_RADIUS", "START_XY",
    "mode_index", "mode_layers", "mode_of_path", "ModeTracker", "AvoidingTask",
    "AvoidingDemonstrator", "DemoConfig",
]
