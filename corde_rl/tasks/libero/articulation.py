"""Scripted primitives for LIBERO's articulated goals: turn a stove's knob on or off (grasp it from above, turn
the wrist about its hinge), open or close a drawer (reach it from the front with the fingers pointing at it,
pinch the handle and pull; push it shut). Each is a sequence of stages with the interface of
``demonstrator.PickPlace``; the joint's target is the middle of the range LIBERO's predicate accepts."""
from __future__ import annotations

import numpy as np

from corde_rl.tasks.base import NoDemonstrator
from corde_rl.tasks.libero.control import (STAGE_LIMIT, finger_axis, fingers_settled, let_go, nearest_turn,
                                           orientation_error, towards, yawed)
from corde_rl.tasks.libero.grasping import choose_grasp

BACK_OFF = 0.06  # metres out from the handle an opening backs off before the next primitive
PUSH_STANDOFF = 0.05  # metres in front of a drawer's face the closed fingers go down before pushing it shut
SLIDE = 2  # mujoco.mjtJoint.mjJNT_SLIDE
PRESHAPE = 0.031  # fingers (m each) at which closing stops before a handle: they settle near 0.022 (it lags)
HANDLE_TILT = 0.3  # radians the fingers point down as they reach a handle: the hand stays above what lies below
PUSH_LEAN = 0.4  # radians a closing push leans the fingers into the drawer: the forearm stays off the cabinet
PUSH_TURN_HEIGHT = 0.06  # metres over the stand-off a closing push turns at (higher, a far-out arm stretches)
RANGES = {"turnon": "default_turnon_ranges", "turnoff": "default_turnoff_ranges", "open": "default_open_ranges",
          "close": "default_close_ranges"}


def articulated_joint(scene, name: str, predicate: str) -> tuple[int, float]:
    """(MuJoCo joint id, target value) of the joint behind goal entity ``name`` (a fixture, or a region on one)
    for ``predicate``: the middle of the range in which LIBERO's check holds."""
    joints = scene.joints(name)
    if not joints:
        raise ValueError(f"LIBERO goal ({predicate} {name}): {name} has no joint")
    joint = scene.model.joint(joints[0]).id
    owner = next((f for f in scene.inner.fixtures_dict.values() if joints[0] in (getattr(f, "joints", None) or [])),
                 None)
    ranges = (getattr(owner, "object_properties", {}) or {}).get("articulation", {}).get(RANGES[predicate])
    if not ranges:
        raise ValueError(f"LIBERO goal ({predicate} {name}): its fixture declares no {RANGES[predicate]}")
    return joint, float(np.mean(ranges))


def is_shut(scene, name: str) -> bool:
    """Whether goal entity ``name`` is a region inside a drawer (or door) that is not open."""
    if name not in scene.inner.object_sites_dict or not scene.joints(name):
        return False
    try:
        joint, target = articulated_joint(scene, name, "open")
    except ValueError:
        return False
    return abs(float(scene.data.qpos[scene.model.jnt_qposadr[joint]]) - target) > 0.05


def drawer_top(scene, region: str) -> float | None:
    """The top of the drawer (or other sliding part) holding goal region ``region`` as it stands now (None where
    ``region`` is no region on a sliding joint)."""
    if region not in scene.inner.object_sites_dict or not scene.joints(region):
        return None
    joint = scene.model.joint(scene.joints(region)[0]).id
    if scene.model.jnt_type[joint] != SLIDE:
        return None
    return float(scene.body_points(int(scene.model.jnt_bodyid[joint]))[:, 2].max())


def drawer_out(scene, region: str) -> np.ndarray:
    """The horizontal unit vector along which the drawer holding goal region ``region`` opens (out of its cabinet)."""
    joint, opened = articulated_joint(scene, region, "open")
    _, shut = articulated_joint(scene, region, "close")
    body = int(scene.model.jnt_bodyid[joint])
    axis = scene.data.xmat[body].reshape(3, 3) @ scene.model.jnt_axis[joint] * np.sign(opened - shut)
    return np.r_[axis[:2], 0.0] / np.linalg.norm(axis[:2])


class TurnKnob:
    """Pinch the knob from above (across its narrow side), turn the wrist about the hinge until the joint is in
    the target range, let go and rise."""

    stages = ("approach", "descend", "grasp", "turn", "release", "retreat")
    holding = ("grasp", "turn")

    def __init__(self, scene, fixture: str, *, style, down: np.ndarray, predicate: str = "turnon"):
        self.scene, self.style, self.down = scene, style, down
        self.joint, self.target = articulated_joint(scene, fixture, predicate)
        self.knob = int(scene.model.jnt_bodyid[self.joint])
        self.stage, self.in_stage, self.wanted, self.turned = 0, 0, None, None

    def done(self) -> bool:
        return self.stage >= len(self.stages)

    def value(self) -> float:
        return float(self.scene.data.qpos[self.scene.model.jnt_qposadr[self.joint]])

    def orientation(self, current_xyzw: np.ndarray) -> np.ndarray:
        if self.wanted is None:
            points = self.scene.body_points(self.knob)
            points = points[points[:, 2] > points[:, 2].max() - 0.02]  # the grip, above the dial's marks
            self.spot = points.mean(0)
            self.top = points[:, 2].max()
            grasp = choose_grasp(points, np.zeros((0, 3)), centre=self.spot, finger_axis=finger_axis(self.down),
                                 rng=self.style.rng)
            self.wanted = yawed(self.down, grasp.turn)
            self.turned = yawed(self.wanted, 1.2 * (self.target - self.value()))
        return self.turned if self.stages[min(self.stage, len(self.stages) - 1)] == "turn" else self.wanted

    def act(self, eef: np.ndarray) -> tuple[np.ndarray, float]:
        s, name = self.style, self.stages[self.stage]
        grip, reached = -1.0, False
        above = np.array([self.spot[0], self.spot[1], self.top + s.hover])
        if name == "approach":
            target = above
            reached = (np.linalg.norm(target - eef) < 0.01 and np.linalg.norm(
                orientation_error(self.scene.robot_state()[3:7], self.wanted)) < 0.05)
        elif name == "descend":
            target = np.array([self.spot[0], self.spot[1], self.top - 0.012])
            reached = np.linalg.norm(target - eef) < 0.006
        elif name in ("grasp", "release"):
            target, grip = eef, (1.0 if name == "grasp" else -1.0)
            reached = self.in_stage > 8
        elif name == "turn":
            target, grip = np.array([self.spot[0], self.spot[1], eef[2]]), 1.0
            low, high = sorted((self.target - 0.1, self.target + 0.1))
            reached = low <= self.value() <= high or abs(self.value() - self.target) < 0.15
        else:  # retreat
            target = above
            reached = abs(target[2] - eef[2]) < 0.02
        self.in_stage += 1
        if reached or self.in_stage > STAGE_LIMIT:
            self.stage, self.in_stage = self.stage + 1, 0
        return towards(eef, target, s.gain), grip


def facing(direction: np.ndarray, tilt: float, *, level: bool = False, flip: bool = False) -> np.ndarray:
    """The gripper orientation (quaternion xyzw) pointing its fingers along the horizontal ``direction`` tipped
    ``tilt`` radians down, closing them in the vertical plane through that direction (``level``: horizontally)."""
    import robosuite.utils.transform_utils as T

    up = np.array([0.0, 0.0, 1.0])
    ahead = np.array([direction[0], direction[1], 0.0]) / np.linalg.norm(direction[:2])
    z = ahead * np.cos(tilt) - up * np.sin(tilt)
    y = np.cross(up, ahead) if level else up - z[2] * z
    y /= np.linalg.norm(y) * (-1 if flip else 1)
    return T.mat2quat(np.stack([np.cross(y, z), y, z], 1)), z


class Drawer:
    """Open a drawer (turn the fingers to point at it, tipped down, from a stand-off in front, pinch its handle, pull along
    the slide until the joint is in the open range, let go, back off) or close it (the same stand-off, the
    closed fingers push its front along the slide)."""

    holding = ("grasp", "pull")

    def __init__(self, scene, region: str, *, style, down: np.ndarray, predicate: str = "open"):
        self.scene, self.style, self.down, self.opening = scene, style, down, predicate == "open"
        self.joint, self.target = articulated_joint(scene, region, predicate)
        if scene.model.jnt_type[self.joint] != SLIDE:
            raise NoDemonstrator(f"LIBERO goal ({predicate} {region}): a hinged door; only sliding drawers are "
                                 "scripted yet")
        self.body = int(scene.model.jnt_bodyid[self.joint])
        self.stages = (("turn", "front", "insert", "grasp", "pull", "release", "back") if self.opening
                       else ("turn", "front", "push", "back"))
        self.stage, self.in_stage, self.wanted, self.last_gap, self.gap_held, self.let_go_at = 0, 0, None, np.inf, None, None

    def done(self) -> bool:
        return self.stage >= len(self.stages)

    def value(self) -> float:
        return float(self.scene.data.qpos[self.scene.model.jnt_qposadr[self.joint]])

    def preshape(self) -> float:
        """The gripper command that half-closes the fingers (what lies below a handle stays clear of them)."""
        return 1.0 if self.scene.robot_state()[7] > PRESHAPE else 0.0

    def _plan(self, current_xyzw: np.ndarray) -> None:
        m, d = self.scene.model, self.scene.data
        axis = d.xmat[self.body].reshape(3, 3) @ m.jnt_axis[self.joint]
        self.out = axis * np.sign(self.target - self.value()) * (1 if self.opening else -1)  # out of the cabinet
        points = self.scene.body_points(self.body)
        reach = points @ self.out
        self.handle = points[reach > reach.max() - 0.012].mean(0)  # the handle (or the front) sticks out most
        self.travel = abs(self.target - self.value())
        self.inward = np.sign(self.target - self.value())  # a closing push goes on to the middle of the shut range
        if self.opening:
            self.wanted, self.approach = facing(-self.out, HANDLE_TILT)
        else:
            # closed fingers pointing down, leant into the drawer, closing along its front (a flat pusher)
            options = [facing(-self.out, np.pi / 2 - PUSH_LEAN, level=True, flip=flip)[0] for flip in (False, True)]
            self.wanted = nearest_turn(options, current_xyzw)
            self.approach = np.array([0.0, 0.0, -1.0])

    def orientation(self, current_xyzw: np.ndarray) -> np.ndarray:
        if self.wanted is None:
            self._plan(current_xyzw)
        return self.wanted

    def act(self, eef: np.ndarray) -> tuple[np.ndarray, float]:
        s, name = self.style, self.stages[self.stage]
        grip, reached = (1.0 if not self.opening else -1.0), False
        standoff = (self.handle - self.approach * 0.12 if self.opening
                    else self.handle + self.out * PUSH_STANDOFF)  # in front of the face, at the handle's height
        low, high = sorted((self.target - 0.01, self.target + 0.01))
        in_range = low - 0.01 <= self.value() <= high + 0.01
        if name == "turn":
            target = standoff + np.array([0.0, 0.0, 0.04 if self.opening else PUSH_TURN_HEIGHT])
            reached = (np.linalg.norm(target - eef) < 0.02 and np.linalg.norm(
                orientation_error(self.scene.robot_state()[3:7], self.wanted)) < 0.08)
        elif name == "front":
            target, grip = standoff, self.preshape()
            reached = np.linalg.norm(target - eef) < 0.01
        elif name == "insert":
            target, grip = self.handle + self.approach * 0.005, self.preshape()
            reached = np.linalg.norm(target - eef) < 0.008
        elif name == "grasp":  # until the fingers stop closing on the handle
            target, grip = eef, 1.0
            gap = self.scene.finger_gap()
            reached = fingers_settled(gap, self.last_gap, steps=self.in_stage, after=4, limit=8)
            self.last_gap = gap
        elif name == "release":
            target, grip = eef, -1.0
            self.gap_held = self.scene.finger_gap() if self.in_stage == 0 else self.gap_held
            reached = let_go(self.scene.finger_gap(), self.gap_held, self.scene.open_gap(), self.in_stage) or self.in_stage > 8
        elif name in ("pull", "push"):
            target, grip = self.handle + self.out * (self.travel + 0.03) * (1 if self.opening else -1), 1.0
            # a push goes on to the middle of the closed range (LIBERO's is 5 mm wide)
            reached = in_range if self.opening else (self.value() - self.target) * self.inward >= 0
        else:  # back off, out of the way
            target = eef + (self.out * 0.1 if self.opening else np.array([0.0, 0.0, 0.1]))
            self.let_go_at = eef.copy() if self.in_stage == 0 else self.let_go_at
            reached = self.in_stage > 12 or self.opening and (eef - self.let_go_at) @ self.out > BACK_OFF
        self.in_stage += 1
        if reached or self.in_stage > STAGE_LIMIT:
            self.stage, self.in_stage = self.stage + 1, 0
        return towards(eef, target, s.gain), grip
