"""Making room: what a drawer would overhang once open (an object it covers cannot be grasped from above), and a free
spot on the table to move that object to first."""
from __future__ import annotations

import numpy as np

from corde_rl.tasks.libero.articulation import articulated_joint
from corde_rl.tasks.libero.control import path_clearance

HAND_CLEAR = 0.05  # metres beyond an object's edge within which something above it blocks a hand coming down
SPOT_DISTANCES = (0.08, 0.10, 0.12, 0.14, 0.16, 0.18, 0.20, 0.25)  # metres from the object's place to the free spots tried
SPOT_CLEAR = 0.015  # metres a spot keeps the object's edge from other objects' hull corners
BASE_CLEAR = 0.45  # metres (horizontally) a spot keeps from the arm's base
TABLE_MARGIN = 0.08  # metres a spot keeps from the table's edge


def opened_points(scene, region: str) -> np.ndarray:
    """The hull points of the drawer behind ``region`` as they would be with it open (the simulator is left as
    it was)."""
    import mujoco

    joint, target = articulated_joint(scene, region, "open")
    snap = scene.snapshot()
    scene.data.qpos[scene.model.jnt_qposadr[joint]] = target
    mujoco.mj_forward(scene.model, scene.data)
    points = scene.body_points(int(scene.model.jnt_bodyid[joint]))
    scene.restore(snap)
    return points


def _footprint(scene, obj: str) -> tuple[np.ndarray, float, np.ndarray]:
    """(centre, horizontal radius, hull points) of ``obj``."""
    hull = scene.entity_points(obj)
    centre = scene.entity_pose(obj)[0]
    return centre, float(np.linalg.norm(hull[:, :2] - centre[:2], axis=1).max()), hull


def overhung(scene, obj: str, points: np.ndarray) -> bool:
    """Whether any of ``points`` lies above ``obj`` within ``HAND_CLEAR`` of its edge (seen from above)."""
    centre, radius, hull = _footprint(scene, obj)
    above = points[points[:, 2] > hull[:, 2].max()]
    return bool((np.linalg.norm(above[:, :2] - centre[:2], axis=1) < radius + HAND_CLEAR).any())


def table_bounds(scene) -> tuple[np.ndarray, np.ndarray] | None:
    """(lower, upper) corners [2] of the table's top, less ``TABLE_MARGIN`` (None in a scene without a table)."""
    m, d = scene.model, scene.data
    try:
        geom = m.geom("table_collision").id
    except KeyError:
        return None
    half = m.geom_size[geom][:2] - TABLE_MARGIN
    return d.geom_xpos[geom][:2] - half, d.geom_xpos[geom][:2] + half


def free_spot(scene, obj: str, *, avoid: np.ndarray, home: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    """A place on the table near ``obj`` where it stands clear of ``avoid`` [n, 3] (an opened drawer) by a hand's
    breadth and of every other object and fixture by ``SPOT_CLEAR`` (its grasp there picks a clear side), no
    farther from ``home`` than it is now (the arm reaches it) and not near the arm's base (a folded arm cannot lift
    there): among the nearest such places, those whose way passes over the lowest neighbours, one at random. Its height is the object's bottom; None where there is
    no such place."""
    centre, radius, hull = _footprint(scene, obj)
    standing = hull[:, 2].min() + 0.005  # above the table, not the table itself
    others, avoid = scene.obstacle_points(obj), np.asarray(avoid)
    others, avoid = others[others[:, 2] > standing], avoid[avoid[:, 2] > standing]
    angles = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
    spots = np.concatenate([centre[:2] + r * np.stack([np.cos(angles), np.sin(angles)], 1) for r in SPOT_DISTANCES])

    def gap(points):
        return np.linalg.norm(spots[:, None] - points[None, :, :2], axis=-1).min(1) if len(points) else np.full(len(spots), np.inf)

    base = scene.data.xpos[scene.model.body("robot0_base").id][:2]
    ok = ((gap(avoid) > radius + HAND_CLEAR)
          & (np.linalg.norm(spots - home[:2], axis=1) <= max(np.linalg.norm(centre[:2] - home[:2]), 0.25))
          & (np.linalg.norm(spots - base, axis=1) >= BASE_CLEAR))
    bounds = table_bounds(scene)
    if bounds is not None:
        ok &= np.all((spots >= bounds[0]) & (spots <= bounds[1]), axis=1)
    room = gap(others) - radius
    if not (ok & (room >= 0)).any():
        return None
    ok &= room >= min(SPOT_CLEAR, room[ok].max())  # in a crowded scene, the roomiest spot that touches nothing
    distance = np.linalg.norm(spots - centre[:2], axis=1)
    nearest = np.flatnonzero(ok & (distance <= distance[ok].min() + 0.04))
    over = np.array([path_clearance(others, centre, np.r_[spots[i], centre[2]]) for i in nearest])
    lowest = nearest[over <= over.min() + 0.01]  # of those, the ways over the lowest neighbours (a short lift)
    return np.r_[spots[int(rng.choice(lowest))], hull[:, 2].min()]
