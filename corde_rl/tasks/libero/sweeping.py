"""Sliding an object aside without a grasp: the closed fingers, pointing down, come down beside it on the side
away from where it goes and push it there along the table (LIBERO-Goal's bowl out from under the top drawer:
a few centimetres of sliding in place of a whole pick-and-place)."""
from __future__ import annotations

import numpy as np

from corde_rl.tasks.libero.control import STAGE_LIMIT, finger_axis, towards, yawed

PUSHER_GAP = 0.02   # metres between the object's edge and the fingers where they come down
PUSH_HEIGHT = 0.6   # of the object's height above its bottom, where the fingers push
OVERSHOOT = 0.01    # metres the fingers push past the spot (the object lags them)
SWEEP_MAX = 0.22    # metres: farther than this an object is carried, not pushed
PUSHER_HALF = 0.03  # metres about the fingers' way within which nothing may stand above their push height


def sweep_start(scene, obj: str, spot: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(where the fingers come down [3], the push direction [3]) to slide ``obj`` to ``spot``, or None where it
    is too far or something stands in the fingers' way above their push height."""
    centre = scene.entity_pose(obj)[0]
    hull = scene.entity_points(obj)
    way = np.r_[spot[:2] - centre[:2], 0.0]
    if np.linalg.norm(way) > SWEEP_MAX or np.linalg.norm(way) < 1e-3:
        return None
    ahead = way / np.linalg.norm(way)
    radius = float(np.max((hull[:, :2] - centre[:2]) @ -ahead[:2]))
    low, high = hull[:, 2].min(), hull[:, 2].max()
    start = centre - ahead * (radius + PUSHER_GAP)
    start[2] = low + PUSH_HEIGHT * (high - low)
    others = scene.obstacle_points(obj)
    rel = others[:, :2] - start[:2]
    along = rel @ ahead[:2]
    beside = np.abs(rel @ np.array([-ahead[1], ahead[0]]))
    in_way = (along > -PUSHER_HALF) & (along < np.linalg.norm(way) + PUSHER_HALF) & (beside < PUSHER_HALF)
    if (others[in_way, 2] > start[2] - 0.01).any():
        return None
    return start, ahead


class Sweep:
    """Above the start, down to the push height, push along the table to the spot (the fingers closed, a flat
    pusher across the way), rise."""

    stages = ("approach", "descend", "push", "rise")
    holding = stages  # the fingers stay closed

    def __init__(self, scene, obj: str, *, spot: np.ndarray, style, down: np.ndarray):
        self.scene, self.obj, self.spot, self.style, self.down = scene, obj, np.asarray(spot, float), style, down
        found = sweep_start(scene, obj, self.spot)
        if found is None:
            raise ValueError(f"no sweep of {obj} to {np.round(self.spot, 3)}: too far, or something in the way")
        self.start, self.ahead = found
        self.travel = float(np.linalg.norm(self.spot[:2] - scene.entity_pose(obj)[0][:2])) + OVERSHOOT
        self.stage, self.in_stage, self.wanted = 0, 0, None

    def done(self) -> bool:
        return self.stage >= len(self.stages)

    def orientation(self, current_xyzw: np.ndarray) -> np.ndarray:
        if self.wanted is None:  # the fingers closing across the way: the palm's long side faces the object
            across = np.arctan2(self.ahead[1], self.ahead[0]) + np.pi / 2
            self.wanted = yawed(self.down, (across - finger_axis(self.down) + np.pi / 2) % np.pi - np.pi / 2)
        return self.wanted

    def act(self, eef: np.ndarray) -> tuple[np.ndarray, float]:
        name = self.stages[self.stage]
        above = self.start + np.array([0.0, 0.0, self.style.hover])
        end = self.start + self.ahead * self.travel
        if name == "approach":
            target = above
            reached = np.linalg.norm(target - eef) < 0.015
        elif name == "descend":
            target = self.start
            reached = np.linalg.norm(target - eef) < 0.008
        elif name == "push":
            target = end
            reached = (eef - self.start) @ self.ahead >= self.travel - 0.005
        else:
            target = np.r_[eef[:2], above[2]]
            reached = abs(target[2] - eef[2]) < 0.02
        self.in_stage += 1
        if reached or self.in_stage > STAGE_LIMIT:
            self.stage, self.in_stage = self.stage + 1, 0
        return towards(eef, target, self.style.gain), 1.0
