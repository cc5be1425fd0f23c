"""Proportional OSC_POSE control for the LIBERO demonstrator's primitives: a position step toward a target,
the rotation that holds a wanted orientation, and orientation helpers (quaternions xyzw, world frame)."""
from __future__ import annotations

import numpy as np

POS_SCALE = 0.05  # metres per unit of OSC_POSE position action (robosuite's default output_max)
ROT_SCALE = 0.5   # radians per unit of rotation action
STAGE_LIMIT = 80  # steps before a stage gives up on its target and moves on
HAND_RADIUS = 0.08  # metres about the gripper's path within which what stands below must pass under the hand
TRANSIT_MARGIN = 0.05  # metres the gripper passes above the highest thing near its path
FAR_OUT = 0.15  # metres (horizontally) from the episode's start beyond which a low hand rises on its way back
RELEASE_LIMIT = 30  # steps a release waits at most for the fingers to open


def let_go(gap: float, gap_held: float, gap_open: float, steps: int) -> bool:
    """Whether a release is over: after 6 steps, once the fingers' gap has grown 1 cm past the grip's (or nearly to
    the open hand's). The fingers lag the command by several steps; a hand that rises before they open lifts
    what it held with it."""
    return steps > 6 and gap >= min(gap_held + 0.01, gap_open - 0.003) or steps > RELEASE_LIMIT


def towards(eef: np.ndarray, target: np.ndarray, gain: float) -> np.ndarray:
    return np.clip((target - eef) / POS_SCALE * gain, -1.0, 1.0)


def path_clearance(points: np.ndarray, start: np.ndarray, end: np.ndarray, radius: float = HAND_RADIUS) -> float:
    """The height of the highest of ``points`` [n, 3] within ``radius`` (horizontally) of the segment from
    ``start`` to ``end`` (-inf where none is): what a hand moving along it must pass over."""
    a, ab = start[:2], end[:2] - start[:2]
    length2 = float(ab @ ab)
    along = np.clip((points[:, :2] - a) @ ab / length2, 0.0, 1.0) if length2 > 1e-12 else np.zeros(len(points))
    near = np.linalg.norm(points[:, :2] - (a + along[:, None] * ab), axis=1) < radius
    return float(points[near, 2].max()) if near.any() else -np.inf


def transit(eef: np.ndarray, goal: np.ndarray, obstacles: np.ndarray, home: np.ndarray) -> np.ndarray:
    """The next waypoint from ``eef`` to ``goal``: ``goal`` itself where nothing near the straight way stands
    higher than ``TRANSIT_MARGIN`` below it (or it lies straight below); otherwise up over what is in the way,
    across, then down. A hand low and far out first heads back toward ``home`` (the episode's start, near the arm's
    base) at its height, then rises: rising far out stretches the arm straight, where it stalls."""
    if np.linalg.norm(goal[:2] - eef[:2]) < 0.03:
        return goal
    safe = path_clearance(obstacles, eef, goal) + TRANSIT_MARGIN
    if safe <= goal[2]:
        return goal
    if eef[2] >= safe - 0.01:
        return np.array([goal[0], goal[1], safe])
    if np.linalg.norm(home[:2] - eef[:2]) > FAR_OUT:
        return np.array([home[0], home[1], eef[2]])
    return np.array([eef[0], eef[1], safe])


def orientation_error(current_xyzw: np.ndarray, wanted_xyzw: np.ndarray) -> np.ndarray:
    """The world-frame axis-angle rotation taking the current orientation to the wanted one."""
    import robosuite.utils.transform_utils as T

    return T.quat2axisangle(T.quat_multiply(wanted_xyzw, T.quat_inverse(current_xyzw)))


def fingers_settled(gap: float, last_gap: float, *, steps: int, after: int, limit: int) -> bool:
    """Whether closing fingers have stopped (their gap moved under 0.5 mm in a step, after ``after`` steps) or
    ``limit`` steps have passed: they lag the command, and what they close on stops them."""
    return steps > after and abs(gap - last_gap) < 5e-4 or steps > limit


def nearest_turn(options: list[np.ndarray], current_xyzw: np.ndarray) -> np.ndarray:
    """Of ``options`` (quaternions xyzw), the one the smallest turn from ``current_xyzw`` reaches, signed so that
    ``orientation_error`` turns the short way round (a quaternion and its negative are one orientation)."""
    best = max(options, key=lambda q: abs(float(q @ current_xyzw)))
    return best * np.sign(float(best @ current_xyzw))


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
