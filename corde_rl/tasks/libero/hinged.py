"""Closing a hinged door (LIBERO-10's microwave): the closed fingers rise over the door, turn to point down with
the palm along it, come down beside its free half and push it along its arc about the hinge until the joint is in
the middle of the closed range (LIBERO's is 5 mm wide). The last step of a plan that first puts an object inside
(``inserting.HandleInsert``)."""
from __future__ import annotations

import numpy as np

from corde_rl.tasks.libero.articulation import articulated_joint
from corde_rl.tasks.libero.control import STAGE_LIMIT, finger_axis, towards, yawed

HINGE = 3  # mujoco.mjtJoint.mjJNT_HINGE
PUSH_AT = 0.75  # of the way from the hinge to the free edge: where the fingers push
PUSH_HEIGHT = 0.6  # of the door's height above its bottom, where the fingers push
STANDOFF = 0.06  # metres behind the pushed face the fingers come down
LEAD = 0.04  # metres ahead of the door's push point the hand is driven (it keeps contact as the door turns)


class HingedDoor:
    """``close``: above the stand-off, down beside the door, push along the arc, rise."""

    stages = ("up", "above", "down", "push", "rise")
    holding = stages  # the fingers stay closed: a flat pusher

    def __init__(self, scene, fixture: str, *, style, down: np.ndarray, predicate: str = "close"):
        if predicate != "close":
            raise ValueError(f"HingedDoor scripts closing only, not '{predicate}'")
        self.scene, self.style, self.down = scene, style, down
        self.joint, self.target = articulated_joint(scene, fixture, predicate)
        if scene.model.jnt_type[self.joint] != HINGE:
            raise ValueError(f"LIBERO goal (close {fixture}): its joint is not a hinge")
        self.body = int(scene.model.jnt_bodyid[self.joint])
        self.inward = np.sign(self.target - self.value())  # the push goes on to the middle of the closed range
        self.stage, self.in_stage, self.wanted, self.entry = 0, 0, None, None

    def done(self) -> bool:
        return self.stage >= len(self.stages)

    def value(self) -> float:
        return float(self.scene.data.qpos[self.scene.model.jnt_qposadr[self.joint]])

    def closed(self) -> bool:
        return (self.value() - self.target) * self.inward >= 0

    def geometry(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(the push point on the door now, the horizontal direction it moves in as the door closes, the door's
        top height)."""
        m, d = self.scene.model, self.scene.data
        axis = d.xmat[self.body].reshape(3, 3) @ m.jnt_axis[self.joint]
        anchor = d.xanchor[self.joint].copy()
        points = self.scene.body_points(self.body)
        radius = np.linalg.norm((points - anchor)[:, :2], axis=1)
        edge = points[radius > radius.max() - 0.01].mean(0)
        low, high = points[:, 2].min(), points[:, 2].max()
        push = anchor + (edge - anchor) * PUSH_AT
        push[2] = low + PUSH_HEIGHT * (high - low)
        ahead = np.sign(self.target - self.value()) * np.cross(axis, push - anchor)
        ahead[2] = 0.0
        return push, ahead / np.linalg.norm(ahead), float(high)

    def orientation(self, current_xyzw: np.ndarray) -> np.ndarray:
        if self.entry is None:
            self.entry = current_xyzw.copy()
        if self.stages[min(self.stage, len(self.stages) - 1)] == "up":  # turning first swings the hand into the door
            return self.entry
        if self.wanted is None:  # fingers closing along the door's face: the palm's long side flat against it
            _, ahead, _ = self.geometry()
            along_face = np.arctan2(ahead[1], ahead[0]) + np.pi / 2
            self.wanted = yawed(self.down, (along_face - finger_axis(self.down) + np.pi / 2) % np.pi - np.pi / 2)
        return self.wanted

    def act(self, eef: np.ndarray) -> tuple[np.ndarray, float]:
        name = self.stages[self.stage]
        push, ahead, top = self.geometry()
        behind = push - ahead * STANDOFF
        if name == "up":  # straight up first: a hand beside the open door (after putting something in) clears it
            target = np.r_[eef[:2], top + self.style.hover]
            reached = eef[2] > top + self.style.hover - 0.02
        elif name == "above":
            target = np.r_[behind[:2], top + self.style.hover]
            reached = np.linalg.norm(target - eef) < 0.02
        elif name == "down":
            target = behind
            reached = np.linalg.norm(target - eef) < 0.01
        elif name == "push":
            target = push + ahead * LEAD
            reached = self.closed()
        else:
            target = np.r_[eef[:2], top + self.style.hover]
            reached = abs(target[2] - eef[2]) < 0.02
        self.in_stage += 1
        if reached or self.in_stage > STAGE_LIMIT:
            self.stage, self.in_stage = self.stage + 1, 0
        return towards(eef, target, self.style.gain), 1.0
