"""Putting an object by its handle into a cavity behind a hinged door (LIBERO-10's mug into the microwave): the
cavity is lower than a hand over the object, so the fingers point level into the cavity, pinch the handle on
the side facing out, lift the object just over the cavity's floor and slide it in, let go and draw back. The
door is then pushed shut by ``hinged.HingedDoor``."""
from __future__ import annotations

import numpy as np

from corde_rl.tasks.base import NoDemonstrator
from corde_rl.tasks.libero.articulation import facing
from corde_rl.tasks.libero.control import STAGE_LIMIT, fingers_settled, let_go, nearest_turn, orientation_error, towards
from corde_rl.tasks.libero.hinged import HINGE

DOOR_SPAN = 0.15  # metres: a hinged body at least this wide is a door (a stove's knob is about 0.1)
BEHIND = 0.05  # metres out from the handle the fingers line up (farther, the hand's back meets what stands behind)
TILT = 0.5  # radians the fingers point down: the hand's back rises over what stands behind the handle
GRASP_YAW = 0.5  # radians the fingers point off the way in as they take the handle (the wrist clear of a neighbour)
INSERT_YAW = 0.2  # ... and as the object goes in (the hand's side clear of the open door)
FLOOR_GAP = 0.03  # metres between the object's bottom and the bottom of the goal region while it is carried in
OUTSIDE = 0.16  # metres short of its place (along the way in) the object is brought before it goes in
SHORT_OF_CENTRE = 0.03  # metres short of the region's centre the object is let go (the hand stays out of the cavity)
WITHDRAW = 0.12  # metres the hand draws back out after letting go


def door_of(scene, region: str) -> int | None:
    """The MuJoCo id of the door's hinge on the fixture holding goal region ``region``: a hinge turning a body more
    than ``DOOR_SPAN`` across (a stove's knob is no door; None where there is none)."""
    site = scene.inner.object_sites_dict.get(region)
    for name in scene.joints(region) + (scene.joints(site.parent_name) if site is not None else []):
        joint = scene.model.joint(name).id
        if scene.model.jnt_type[joint] == HINGE and np.ptp(
                scene.body_points(int(scene.model.jnt_bodyid[joint])), 0).max() > DOOR_SPAN:
            return joint
    return None


def inward(scene, region: str, joint: int) -> np.ndarray:
    """The horizontal unit vector into the cavity of ``region``: from its door, turned shut about its hinge, to the
    region's centre."""
    m, d = scene.model, scene.data
    points = scene.body_points(int(m.jnt_bodyid[joint]))
    anchor, axis = d.xanchor[joint], d.xaxis[joint]
    angle = float(min(m.jnt_range[joint], key=abs)) - float(d.qpos[m.jnt_qposadr[joint]])  # the range's end at 0: shut
    rel = points - anchor  # Rodrigues: the door's points as they stand shut
    shut = anchor + rel * np.cos(angle) + np.cross(axis, rel) * np.sin(angle) + np.outer(rel @ axis, axis) * (
        1 - np.cos(angle))
    way = scene.entity_pose(region)[0][:2] - shut.mean(0)[:2]
    return np.r_[way / np.linalg.norm(way), 0.0]


class HandleInsert:
    """Level fingers line up behind the handle, reach it, pinch, lift the object over the cavity's floor, bring it
    before the opening, slide it in, let go and draw back."""

    stages = ("turn", "behind", "reach", "grasp", "lift", "before", "insert", "release", "withdraw")
    holding = ("grasp", "lift", "before", "insert")

    def __init__(self, scene, obj: str, *, region: str, style, down: np.ndarray):
        self.scene, self.obj, self.region, self.style = scene, obj, region, style
        joint = door_of(scene, region)
        if joint is None:
            raise ValueError(f"LIBERO goal (in {obj} {region}): {region} is behind no hinged door")
        self.way_in = inward(scene, region, joint)
        centre = scene.entity_pose(obj)[0]
        parts = scene.entity_parts(obj)
        reach = [np.linalg.norm(p.mean(0)[:2] - centre[:2]) for p in parts]
        self.handle = parts[int(np.argmax(reach))].mean(0) - centre  # the part standing farthest out
        if self.handle[:2] @ self.way_in[:2] > -0.02:
            raise NoDemonstrator(f"LIBERO goal (in {obj} {region}): its handle does not face out of the opening")
        self.pointing, self.pointing_in = self.turned(GRASP_YAW), self.turned(INSERT_YAW)
        self.stage, self.in_stage, self.wanted, self.inserting = 0, 0, None, None
        self.last_gap, self.gap_held, self.start = np.inf, None, None
        region_site = scene.inner.object_sites_dict[region]
        frame = np.array(scene.inner.sim.data.get_site_xmat(region)).reshape(3, 3)
        self.region_half = np.abs(frame @ region_site.size)

    def turned(self, yaw: float) -> np.ndarray:
        """The way in turned by ``yaw`` radians (clockwise seen from above)."""
        c, s = np.cos(yaw), np.sin(yaw)
        w = self.way_in
        return np.array([c * w[0] + s * w[1], -s * w[0] + c * w[1], 0.0])

    @staticmethod
    def level_fingers(pointing: np.ndarray) -> list[np.ndarray]:
        """The two orientations (about the pointing axis) of fingers along ``pointing``, tipped ``TILT`` down,
        closing level."""
        return [facing(pointing, TILT, level=True, flip=flip)[0] for flip in (False, True)]

    def done(self) -> bool:
        return self.stage >= len(self.stages)

    def orientation(self, current_xyzw: np.ndarray) -> np.ndarray:
        if self.wanted is None:  # the smaller turn, the short way round
            self.wanted = nearest_turn(self.level_fingers(self.pointing), current_xyzw)
            self.inserting = nearest_turn(self.level_fingers(self.pointing_in), self.wanted)
        inserting = self.stages[min(self.stage, len(self.stages) - 1)] in ("before", "insert")
        return self.inserting if inserting else self.wanted

    def act(self, eef: np.ndarray) -> tuple[np.ndarray, float]:
        name = self.stages[self.stage]
        centre = self.scene.entity_pose(self.obj)[0]
        bottom = self.scene.entity_points(self.obj)[:, 2].min()
        handle = centre + self.handle
        region = self.scene.entity_pose(self.region)[0]
        place = region - self.way_in * SHORT_OF_CENTRE  # where the object's centre goes
        lifted = region[2] - self.region_half[2] + FLOOR_GAP  # its bottom while carried in
        grip, reached = -1.0, False
        if name == "turn":
            target = handle - self.pointing * BEHIND + np.array([0.0, 0.0, 0.05])
            reached = (np.linalg.norm(target - eef) < 0.02 and np.linalg.norm(
                orientation_error(self.scene.robot_state()[3:7], self.wanted)) < 0.08)
        elif name == "behind":
            target = handle - self.pointing * BEHIND
            reached = np.linalg.norm(target - eef) < 0.01
        elif name == "reach":
            target = handle + self.pointing * 0.005
            reached = np.linalg.norm(target - eef) < 0.006
        elif name == "grasp":  # until the fingers stop closing
            target, grip = eef, 1.0
            gap = self.scene.finger_gap()
            reached = fingers_settled(gap, self.last_gap, steps=self.in_stage, after=4, limit=12)
            self.last_gap = gap
        elif name == "lift":
            target, grip = eef + np.array([0.0, 0.0, lifted - bottom]), 1.0
            reached = abs(lifted - bottom) < 0.01
        elif name == "before":  # the object's centre on the way in, outside the opening, at the carried height
            goal = place - self.way_in * OUTSIDE
            target, grip = eef + np.r_[goal[:2] - centre[:2], lifted - bottom], 1.0
            reached = np.linalg.norm(goal[:2] - centre[:2]) < 0.015
        elif name == "insert":
            target, grip = eef + np.r_[place[:2] - centre[:2], lifted - bottom], 1.0
            reached = np.linalg.norm(place[:2] - centre[:2]) < 0.01
        elif name == "release":
            target = eef
            self.gap_held = self.scene.finger_gap() if self.in_stage == 0 else self.gap_held
            reached = let_go(self.scene.finger_gap(), self.gap_held, self.scene.open_gap(), self.in_stage)
        else:  # withdraw
            target = eef - self.way_in * 0.05
            self.start = eef.copy() if self.in_stage == 0 else self.start
            reached = (self.start - eef) @ self.way_in > WITHDRAW
        self.in_stage += 1
        if reached or self.in_stage > STAGE_LIMIT:
            self.stage, self.in_stage = self.stage + 1, 0
        return towards(eef, target, self.style.gain), grip
