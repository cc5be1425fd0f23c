"""Proportional OSC_POSE control for the LIBERO demonstrator's primitives: a position step toward a target,
the rotation that holds a wanted orientation, and orientation helpers (quaternions xyzw, world frame)."""
from __future__ import annotations

import numpy as np

POS_SCALE = 0.05  # metres per unit of OSC_POSE position action (robosuite's default output_max)
ROT_SCALE = 0.5   # radians per unit of rotation action
STAGE_LIMIT = 80  # steps before a stage gives up on its target and moves on


def towards(eef: np.ndarray, target: np.ndarray, gain: float) -> np.ndarray:
    return np.clip((target - eef) / POS_SCALE * gain, -1.0, 1.0)


def orientation_error(current_xyzw: np.ndarray, wanted_xyzw: np.ndarray) -> np.ndarray:
    """The world-frame axis-angle rotation taking the current orientation to the wanted one."""
    import robosuite.utils.transform_utils as T

    return T.quat2axisangle(T.quat_multiply(wanted_xyzw, T.quat_inverse(current_xyzw)))


def hold_orientation(current_xyzw: np.ndarray, wanted_xyzw: np.ndarray) -> np.ndarray:
    return np.clip(orientation_error(current_xyzw, wanted_xyzw) / ROT_SCALE, -1.0, 1.0)


def finger_axis(quat_xyzw: np.ndarray) -> float:
    """The horizontal angle (radians) along which a gripper at this orientation closes its fingers (its y axis)."""
    import robosuite.utils.transform_utils as T

    y = T.quat2mat(quat_xyzw)[:, 1]
    return float(np.arctan2(y[1], y[0]))


def yawed(quat_xyzw: np.ndarray, yaw: float) -> np.ndarray:
    """``quat_xyzw`` turned by ``yaw`` radians about the world's vertical."""
    import robosuite.utils.transform_utils as T

    return T.quat_multiply(np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]), quat_xyzw)
