"""Scripted LIBERO demonstrations from privileged state: each goal predicate becomes a primitive, each
primitive a sequence of stages driven by proportional OSC_POSE control toward targets read from the
simulator (object and region poses). Human-like variation per episode: speed, hover height, approach
offsets and short hesitations. The stage index is kept as the step's ``phase`` (analysis only).

Primitives: pick and place (``On`` / ``In`` an object or region; grasps from ``grasping``), and in
``articulation`` a knob (``Turnon`` / ``Turnoff``) and a drawer (``Open`` / ``Close``, and an opening before a
placement into a shut drawer, with the object it would cover first slid aside by ``sweeping`` or carried aside);
``In`` a cavity behind a hinged door by the object's handle (``inserting``) and that door's ``Close``
(``hinged``). Any other goal (opening a hinged door, an unknown predicate) raises ``NoDemonstrator`` naming it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from corde_rl.tasks.base import NoDemonstrator
from corde_rl.tasks.libero.articulation import Drawer, TurnKnob, drawer_out, drawer_top, is_shut
from corde_rl.tasks.libero.clearing import free_spot, opened_points, overhung
from corde_rl.tasks.libero.control import (FAR_OUT, STAGE_LIMIT, finger_axis, fingers_settled, let_go, hold_orientation, RELEASE_LIMIT, orientation_error,
                                           path_clearance, towards, transit, yawed)
from corde_rl.tasks.libero.grasping import choose_grasp, narrowest_width
from corde_rl.tasks.libero.hinged import HingedDoor
from corde_rl.tasks.libero.inserting import HandleInsert, door_of
from corde_rl.tasks.libero.sweeping import Sweep, sweep_start

PICK_PLACE_STAGES = ("approach", "descend", "grasp", "lift", "carry", "lower", "release", "retreat")
EMPTY_GAP = 0.004  # metres: fingers closed nearer than this hold nothing
MAX_REGRASPS = 4
REST_STEP = 0.001  # metres a step under which an object a retry grasps again counts as at rest
STUCK_TURN = 0.3  # radians of turn left, and
STUCK_STEPS = 10  # steps without getting nearer, after which an approach within 2 cm of its hover goes on
HIGH_STALL = 0.02  # metres above its grip height at which a rim grasp's stopped descent counts as blocked
CENTRE_STEPS = 10  # steps a retreat spends at most centring the open hand over what it let go
RELEASE_GAP = 0.015  # the held object's bottom over the destination's top when it is let go (m)
CARRY_GAP = 0.03  # the held object's bottom over the highest thing near its way when carried (m)
SHUT_FORWARD = 0.03  # metres toward its front of a drawer's region centre an object goes, in a drawer shut after
FINGER_REACH = 0.045  # metres from the grip the open fingers reach (in a shared container they stay inside it)
SHARED_GAP = 0.02  # metres between objects placed side by side on one region (at their narrowest)
BRISK_SPEED = 0.9  # the slowest speed (of DEMO_DEFAULTS' range) a plan with a drawer or knob runs at
BRISK_GAIN = 1.3  # a brisk pick-and-place's factor on the gain of its empty hand's moves in free space
BRISK_TURN = 0.8  # radians of turn left below which a brisk approach already moves
BRISK_TOLERANCE = 1.8  # a brisk pick-and-place's factor on its hover and carry tolerances
DEMO_DEFAULTS = {"speed": [0.7, 1.0], "hover": [0.06, 0.10], "offset": 0.006, "pause_prob": 0.01, "pause_max": 4,
                 "yaw_jitter": 0.1}


@dataclass(kw_only=True)
class Style:
    """One episode's manner: gain on the proportional step, hover height, grasp offset, hesitations."""

    gain: float
    hover: float
    offset: np.ndarray
    pause_prob: float
    pause_max: int
    yaw_jitter: float
    rng: np.random.Generator

    @classmethod
    def draw(cls, rng: np.random.Generator, cfg: dict) -> "Style":
        lo, hi = cfg["speed"]
        return cls(gain=float(rng.uniform(lo, hi)) * 2.0, hover=float(rng.uniform(*cfg["hover"])),
                   offset=rng.uniform(-1, 1, 3) * np.array([cfg["offset"], cfg["offset"], 0.0]),
                   pause_prob=float(cfg["pause_prob"]), pause_max=int(cfg["pause_max"]),
                   yaw_jitter=float(cfg["yaw_jitter"]), rng=rng)


def primitives(goal) -> list[tuple[str, tuple[str, ...]]]:
    """The goal's predicates as (primitive, arguments), in the BDDL's order but a knob's turn first (the stove's
    knob is reached before pots stand on the stove) and a closing one last (a drawer or door is shut once what
    goes inside is in)."""
    out = []
    for pred in goal:
        name = pred[0].lower()
        if name in ("on", "in") and len(pred) == 3:
            out.append(("pick_place", tuple(pred[1:])))
        elif name in ("turnon", "turnoff", "open", "close") and len(pred) == 2:
            out.append((name, tuple(pred[1:])))
        else:
            raise NoDemonstrator(f"no scripted primitive for the goal predicate {pred} yet")
    return sorted(out, key=lambda p: {"turnon": 0, "turnoff": 0, "close": 2}.get(p[0], 1))


def spread_on_shared(scene, plan: list[tuple[str, tuple]]) -> list[tuple[str, tuple]]:
    """``plan`` with the objects placed on one region given places side by side along the region's longer side,
    ``SHARED_GAP`` apart at their narrowest where the region allows (a third argument: the offset from the
    region's centre, world frame); both moka pots at the centre of one burner would knock each other over."""
    shared = {}
    for kind, args in plan:
        if kind == "pick_place" and args[1] in scene.inner.object_sites_dict:
            shared.setdefault(args[1], []).append(args[0])
    out = []
    for kind, args in plan:
        objects = shared.get(args[1], []) if kind == "pick_place" else []
        if len(objects) > 1:
            region = scene.inner.object_sites_dict[args[1]]
            frame = np.array(scene.inner.sim.data.get_site_xmat(args[1])).reshape(3, 3)
            axis = int(np.argmax(np.abs(region.size[:2])))
            half = abs(float(region.size[axis]))
            widths = [narrowest_width(scene.entity_points(name)) for name in objects]
            step = min(np.mean(widths) + SHARED_GAP, 1.8 * half / (len(objects) - 1))  # the outer centres within 90 %
            if region.parent_name not in scene.inner.fixtures_dict:  # a container (a basket): its walls stand at the
                step = min(step, 2 * max(half - FINGER_REACH, 0.0) / (len(objects) - 1))  # edge; the fingers stay in
            args = args + (frame[:, axis] * step * (objects.index(args[0]) - (len(objects) - 1) / 2),)
        out.append((kind, args))
    return out


def with_openings(scene, plan: list[tuple[str, tuple]], *, home: np.ndarray, rng: np.random.Generator) -> list[tuple[str, tuple]]:
    """``plan`` with an opening before each placement into a region of a drawer that is shut, and before that
    opening, where the open drawer would hang over the object to place, a move of that object to a free spot
    (its destination a position, not a name)."""
    out = []
    for kind, args in plan:
        if kind == "pick_place" and is_shut(scene, args[1]) and ("open", (args[1],)) not in out:
            drawer = opened_points(scene, args[1])
            spot = free_spot(scene, args[0], avoid=drawer, home=home, rng=rng) if overhung(
                scene, args[0], drawer) else None
            if spot is not None:  # slid there where it can be, else carried
                out.append(("sweep" if sweep_start(scene, args[0], spot) is not None else "pick_place", (args[0], spot)))
            out.append(("open", (args[1],)))
        out.append((kind, args))
    return out


def make_primitive(scene, kind: str, *, args: tuple[str, ...], style: "Style", down: np.ndarray, home: np.ndarray,
                   brisk: bool = False, shut: frozenset = frozenset()):
    """``kind``'s primitive on ``args``; ``down`` and ``home``: the gripper's orientation (pointing down) and
    position at the episode's start; ``brisk``: the plan has a knob or drawer (it is long: looser tolerances);
    ``shut``: the goal entities the plan closes."""
    if kind == "pick_place" and isinstance(args[1], str) and door_of(scene, args[1]) is not None:
        return HandleInsert(scene, args[0], region=args[1], style=style, down=down)
    if kind == "close" and door_of(scene, args[0]) is not None:
        return HingedDoor(scene, args[0], style=style, down=down)
    if kind == "pick_place":
        return PickPlace(scene, args[0], destination=args[1], style=style, down=down, home=home,
                         offset=args[2] if len(args) > 2 else None, brisk=brisk, shut_after=args[1] in shut)
    if kind == "sweep":
        return Sweep(scene, args[0], spot=args[1], style=style, down=down)
    kind_class = TurnKnob if kind in ("turnon", "turnoff") else Drawer
    return kind_class(scene, args[0], style=style, down=down, predicate=kind)


class PickPlace:
    """Turn the fingers across the object's narrow side (any yaw for a round one), hover over it, descend to
    grasp below its top, close, lift clear of the destination, carry, lower and release."""

    stages = PICK_PLACE_STAGES
    holding = ("grasp", "lift", "carry", "lower")  # stages with the gripper closed (kept closed in a pause)

    def __init__(self, scene, obj: str, *, destination: str | np.ndarray, style: Style, down: np.ndarray,
                 home: np.ndarray, offset: np.ndarray | None = None, brisk: bool = False, shut_after: bool = False):
        self.scene, self.obj, self.dest, self.style, self.down, self.home = scene, obj, destination, style, down, home
        self.brisk = brisk  # in a plan with a drawer or knob: looser tolerances, turns that overlap the way
        self.tolerance = BRISK_TOLERANCE if brisk else 1.0
        self.dest_offset = np.zeros(3) if offset is None else np.asarray(offset, dtype=float)
        self.aside = not isinstance(destination, str)  # moved out of the way to a spot, not to a goal
        self.stage, self.timer, self.lift_z, self.in_stage, self.last_eef = 0, 0, None, 0, None
        self.wanted, self.top_z, self.grasp, self.held, self.release_z = None, None, None, None, None
        self.chosen_at, self.backing, self.entry, self.last_centre, self.failed_turn = None, None, None, None, None
        self.best_approach, self.since_better = (np.inf, np.inf), 0  # an approach's closest offset and turn so far
        self.gap_open, self.gap_held, self.last_gap, self.regrasps = scene.open_gap(), None, np.inf, 0
        self.blocked = []  # rim spots (offsets from the object) whose descent a wall stopped
        self.drawer_top = None if self.aside else drawer_top(scene, destination)
        # into a drawer the plan shuts afterwards: the way it opens, the side a rim grasp holds (on the far side the
        # hand meets the cabinet above the drawer) and toward which the object is let go
        self.front = drawer_out(scene, destination) if shut_after and self.drawer_top is not None else None

    def orientation(self, current_xyzw: np.ndarray) -> np.ndarray:
        """The gripper orientation this primitive holds, chosen from the object's shape and its neighbours at its
        first step, and again while the object moves (settling, sliding off a support) before the descent."""
        centre = self.scene.entity_pose(self.obj)[0]
        moving = self.regrasps > 0 and self.last_centre is not None and np.linalg.norm(
            centre - self.last_centre) > REST_STEP  # a retry's object falling back (tilted: a bowl's rim looks a handle)
        self.last_centre = centre
        settling = self.stage == 0 and self.chosen_at is not None and (
            np.linalg.norm(centre - self.chosen_at) > 0.01 or moving)
        if self.wanted is None or settling:  # chosen again while the object still moves before the descent
            self.chosen_at = centre
            points = self.scene.entity_points(self.obj)
            self.top_z = points[:, 2].max() - centre[2]
            self.grasp = choose_grasp(points, self.scene.obstacle_points(self.obj), centre=centre + self.style.offset,
                                      finger_axis=finger_axis(self.down), rng=self.style.rng,
                                      parts=self.scene.entity_parts(self.obj), blocked=self.blocked,
                                      near=None if self.front is None else self.front[:2], prefer_turn=self.failed_turn)
            jitter = self.style.yaw_jitter
            self.wanted = yawed(self.down, self.grasp.turn + float(self.style.rng.uniform(-jitter, jitter)))
        if self.backing is None:  # a large turn far out (after a drawer) twists a stretched arm: it waits (a retry's
            # turn stays near the one the wrist holds, grasping.RETRY_TURN)
            far = np.linalg.norm(self.home[:2] - self.scene.robot_state()[:2]) > FAR_OUT
            self.backing = bool(far and not self.regrasps and np.linalg.norm(orientation_error(current_xyzw, self.wanted)) > 0.3)
            self.entry = current_xyzw.copy()
        return self.entry if self.backing else self.wanted

    def done(self) -> bool:
        return self.stage >= len(self.stages)

    def destination(self) -> np.ndarray:
        """Where the object goes: a goal object's or region's position, or a spot on the table."""
        if self.aside:
            return self.dest
        forward = 0.0 if self.front is None else SHUT_FORWARD * self.front  # clear of the cabinet over the drawer
        return self.scene.entity_pose(self.dest)[0] + self.dest_offset + forward

    def release_height(self, eef: np.ndarray, obj: np.ndarray, dest: np.ndarray) -> float:
        """The grip height at which the held object's bottom is just above the destination (an object's top,
        a region's site, a spot)."""
        if not self.aside and self.dest in self.scene.inner.obj_body_id:
            surface = self.scene.entity_points(self.dest)[:, 2].max()
            return float(surface + RELEASE_GAP + self.hanging(eef))
        return float(dest[2] + RELEASE_GAP + self.hanging(eef))

    def carry_z(self, eef: np.ndarray, obj: np.ndarray, dest: np.ndarray) -> float:
        """The grip height to carry the object at: to a goal, 20 cm over the destination (over a basket's rim); into
        a drawer, and aside to a spot, only ``CARRY_GAP`` between its bottom and the drawer's walls or what stands
        near the way."""
        if self.drawer_top is not None:  # into an open drawer: just over its walls (20 cm over it is out of reach)
            return max(eef[2] + 0.05, self.drawer_top + self.hanging(eef) + CARRY_GAP)
        if not self.aside:
            return max(eef[2] + 0.1, dest[2] + 0.2)
        clear = path_clearance(self.scene.obstacle_points(self.obj), obj, dest)
        return max(eef[2] + 0.05, clear + self.hanging(eef) + CARRY_GAP)

    def hanging(self, eef: np.ndarray) -> float:
        """How far the held object's bottom hangs below the grip site."""
        return float(eef[2] - self.scene.entity_points(self.obj)[:, 2].min())

    def act(self, eef: np.ndarray) -> tuple[np.ndarray, float]:
        """(position action [3], gripper) for this step; advances the stage when its target is reached."""
        s = self.style
        obj, _ = self.scene.entity_pose(self.obj)
        dest = self.destination()
        top = obj[2] + self.top_z
        turn_left = np.linalg.norm(orientation_error(self.scene.robot_state()[3:7], self.wanted))
        name = self.stages[self.stage]
        grip, reached = -1.0, False
        spot = obj + s.offset + np.r_[self.grasp.offset, 0.0]
        if name == "approach":  # a large turn first (after a primitive that pointed the fingers elsewhere)
            hover = np.array([spot[0], spot[1], top + s.hover])
            if self.backing:  # far out and turned away: back toward the start first, turning only there
                target = np.r_[self.home[:2], eef[2]]
                self.backing = np.linalg.norm(self.home[:2] - eef[:2]) > FAR_OUT / (1 if self.brisk else 2)
            elif turn_left < (BRISK_TURN if self.brisk else 0.3):
                target = transit(eef, hover, self.scene.obstacle_points(self.obj), self.home)
            else:
                target = eef
            off = np.linalg.norm(hover - eef)
            if off < self.best_approach[0] - 0.001 or turn_left < self.best_approach[1] - 0.01:
                self.best_approach, self.since_better = (min(off, self.best_approach[0]),
                                                         min(turn_left, self.best_approach[1])), 0
            self.since_better += 1
            stuck = self.since_better > STUCK_STEPS and off < 0.02 * self.tolerance and turn_left < STUCK_TURN
            reached = off < 0.01 * self.tolerance and turn_left < 0.05 or stuck  # stuck: the arm at a limit of its
            # reach or wrist, short of the hover; it grasps from there
        elif name == "descend":
            target = np.array([spot[0], spot[1], obj[2] + self.grasp.height])
            reached = np.linalg.norm(target - eef) < 0.008
        elif name == "grasp":  # until the fingers stop closing (they lag the command)
            target, grip = eef, 1.0
            self.timer += 1
            gap = self.scene.finger_gap()
            reached = fingers_settled(gap, self.last_gap, steps=self.timer, after=5 if self.brisk else 8, limit=RELEASE_LIMIT)
            self.last_gap = gap
        elif name == "lift":
            target, grip = np.array([eef[0], eef[1], self.lift_z]), 1.0
            reached = abs(target[2] - eef[2]) < 0.02
        elif name == "carry":
            target, grip = np.array([dest[0] + self.held[0], dest[1] + self.held[1], self.lift_z]), 1.0
            reached = np.linalg.norm(target[:2] - eef[:2]) < 0.01 * self.tolerance
        elif name == "lower":  # the object itself onto the destination, however it has slipped in the hand
            target, grip = np.array([eef[0] + dest[0] - obj[0], eef[1] + dest[1] - obj[1], self.release_z]), 1.0
            reached = abs(target[2] - eef[2]) < 0.01
        elif name == "release":
            target = eef
            self.timer += 1
            self.gap_held = self.scene.finger_gap() if self.timer == 1 else self.gap_held
            reached = let_go(self.scene.finger_gap(), self.gap_held, self.gap_open, self.timer)
        elif np.linalg.norm(self.grasp.offset) == 0 and self.in_stage < CENTRE_STEPS and np.linalg.norm(
                obj[:2] - eef[:2]) > 0.004:  # a retreat from a centred grasp: the open hand centres over the object
            target = np.r_[obj[:2], eef[2]]  # first (an off-centre hand's finger still touches it, lifts it)
        else:  # retreat (from a spot moved to on the way: only clear of the object)
            target = np.array([eef[0], eef[1], self.release_z + 0.06 if self.aside else self.lift_z])
            reached = abs(target[2] - eef[2]) < 0.02
        self.in_stage += 1
        moved = np.linalg.norm(eef - self.last_eef) if self.last_eef is not None else np.inf
        self.last_eef = eef.copy()
        stalled = (name in ("descend", "lower") and self.in_stage > 5 or name == "carry" and self.in_stage > 10) and (
            moved < 5e-4)  # blocked by contact, or carrying at the edge of reach (lower from there)
        blocked = name == "descend" and stalled and self.grasp.rim and eef[2] - target[2] > HIGH_STALL
        if blocked:  # a finger on a wall around the object, well above the rim: another side, without closing
            self.blocked.append(self.grasp.offset)
        if (blocked or (name == "grasp" and reached or name in ("lift", "carry", "lower")) and self.scene.finger_gap() < EMPTY_GAP) and (
                self.regrasps < MAX_REGRASPS):  # closed on nothing, or it slipped out (also on the way): open, choose again, retry
            self.stage, self.timer, self.in_stage, self.wanted, self.backing = 0, 0, 0, None, None
            self.regrasps, self.failed_turn = self.regrasps + 1, self.grasp.turn
            self.best_approach, self.since_better = (np.inf, np.inf), 0
            return towards(eef, np.r_[eef[:2], eef[2] + 0.02], s.gain), -1.0
        if reached or stalled or self.in_stage > STAGE_LIMIT:
            if name == "grasp":
                self.lift_z = self.carry_z(eef, obj, dest)
                self.held, self.release_z = eef[:2] - obj[:2], self.release_height(eef, obj, dest)
            self.stage, self.timer, self.in_stage = self.stage + 1, 0, 0
        fast = self.brisk and name in ("approach", "retreat")  # the empty hand's moves in free space
        return towards(eef, target, s.gain * (BRISK_GAIN if fast else 1.0)), grip


def run_episode(scene, rng: np.random.Generator, *, max_steps: int, cfg: dict) -> dict:
    """One scripted episode from the scene's current start: the policy's features [T, F], actions [T, 7],
    the stage index [T] (phase; ``stage_names`` names them), the simulator's state before each step [T, S] (``sim_state``, LIBERO's
    ``states``) and whether LIBERO's check passed."""
    style = Style.draw(rng, cfg)
    start = scene.robot_state()
    down, home = start[3:7].copy(), start[:3].copy()  # LIBERO's starts point the gripper down
    kinds = with_openings(scene, spread_on_shared(scene, primitives(scene.spec.goal)), home=home, rng=rng)
    brisk = any(kind not in ("pick_place", "sweep") for kind, _ in kinds)
    if brisk:  # a long plan: the fast end of the manners (a slow one runs out of the horizon)
        style.gain = max(style.gain, 2.0 * BRISK_SPEED)
    shut = frozenset(args[0] for kind, args in kinds if kind == "close")
    plan = [make_primitive(scene, kind, args=args, style=style, down=down, home=home, brisk=brisk, shut=shut)
            for kind, args in kinds]
    stage_names = [f"{kind} {stage}" for (kind, _), primitive in zip(kinds, plan) for stage in primitive.stages]
    features, actions, phases, states = [], [], [], []
    offset, pause = 0, 0
    for _ in range(max_steps):
        while plan and plan[0].done():
            offset += len(plan.pop(0).stages)
        if not plan:
            break
        state = scene.robot_state()
        if pause == 0 and rng.random() < style.pause_prob:
            pause = int(rng.integers(1, style.pause_max + 1))
        action = np.zeros(7)
        primitive = plan[0]
        action[3:6] = hold_orientation(state[3:7], primitive.orientation(state[3:7]))
        if pause > 0:
            pause -= 1
            action[6] = 1.0 if primitive.stages[primitive.stage] in primitive.holding else -1.0
        else:
            action[:3], action[6] = primitive.act(state[:3])
        features.append(scene.features())
        states.append(scene.flat_state())
        actions.append(action)
        phases.append(offset + min(primitive.stage, len(primitive.stages) - 1))
        scene.step(action)
        if scene.success():
            break
    return {"features": np.array(features), "action": np.array(actions, dtype=np.float32),
            "phase": np.array(phases, dtype=np.int64), "sim_state": np.array(states), "success": scene.success(),
            "steps": len(actions), "stage_names": stage_names}


def start_seed(seed: int, task: int, attempt: int) -> int:
    """numpy's seed for a demonstration's start (split word 1: never an evaluation row's, corde_rl.tasks.libero.env)."""
    return int(np.random.SeedSequence([seed, 1, task, attempt, 7]).generate_state(1)[0])


def demonstrations(suite: str, *, per_task: list[int], seed: int, max_steps: int, cfg: dict, entity_slots: int,
                   joint_slots: int, neighbour_slots: int = 0, progress=None, max_tries: int = 4) -> tuple[list[dict], dict]:
    """``per_task[t]`` successful scripted episodes of each task t of ``suite``, each from a start its placement
    sampler drew that is none of LIBERO's 50 evaluation starts: (demos, per-task success before filtering)."""
    from corde_rl.tasks.libero.scene import Scene
    from corde_rl.tasks.libero.suites import suite_tasks

    specs = suite_tasks(suite)
    one_hot = np.eye(len(specs), dtype=np.float32)
    demos, stats = [], {"demo_success_before_filter": {}, "demo_episodes_tried": {}, "demo_starts_rejected": {}}
    for t, spec in enumerate(specs):
        if per_task[t] == 0:
            continue
        scene = Scene(spec, entity_slots=entity_slots, joint_slots=joint_slots, neighbour_slots=neighbour_slots)
        fixed = []
        for state in spec.init_states():
            scene.reset_to(state)
            fixed.append(scene.placement())
        rng = np.random.default_rng([seed, t, 11])
        kept, tried, rejected = [], 0, 0
        while len(kept) < per_task[t]:
            if tried >= max_tries * per_task[t] and len(kept) < tried / (2 * max_tries):
                raise RuntimeError(f"libero: the scripted demonstrator solved {len(kept)} of {tried} episodes of "
                                   f"{suite} task {t} ({spec.name})")
            scene.reset_sampled(start_seed(seed, t, tried + rejected))
            if min(np.abs(scene.placement() - f).max() for f in fixed) < 1e-3:
                rejected += 1  # one of the evaluation's starts: never a demonstration's
                continue
            episode = run_episode(scene, rng, max_steps=max_steps, cfg=cfg)
            tried += 1
            if episode["success"]:
                obs = np.concatenate([episode["features"], np.repeat(one_hot[t][None], episode["steps"], 0)], 1)
                kept.append({"observation": obs.astype(np.float32), "action": episode["action"],
                             "phase": episode["phase"], "sim_state": episode["sim_state"], "task": t})
                if progress is not None:
                    progress.update(1)
        scene.close()
        demos += kept
        stats["demo_success_before_filter"][spec.name] = len(kept) / tried
        stats["demo_episodes_tried"][spec.name] = tried
        stats["demo_starts_rejected"][spec.name] = rejected
    return demos, stats
