"""Where and how the fingers take an object: a grasp chosen from the object's hull and its neighbours."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROUND = 1.15     # closing directions within this factor of the narrowest are equally good (the choice is random)
GRASP_WIDTH = 0.07  # the widest extent (m) the open fingers (8 cm apart) close across
# seen from above, around the grasp point: (half length along the finger axis, half width across it, height above
# the grip site) of the palm and of the fingers; a neighbour inside either footprint, and higher, is hit
HAND_FOOTPRINTS = ((0.11, 0.04, 0.03), (0.055, 0.015, -0.02))
CLEARANCE = 0.015   # metres the chosen footprints keep from every neighbour where possible
RIM_INSET, RIM_DEPTH = 0.008, 0.02  # a rim grasp: in from the outer edge, down from the top (m)
LOW_RIM = 0.5  # a rim grasp stays above this fraction of the object's height (a 2 cm plate's rim)
GRASP_DEPTH = 0.05  # a centred grasp: this far below the top, or 40% of the height for a short object (m)
PALM_REACH = 0.03  # a grasp at most this far below a thin top (the palm sits 3.5 cm above the grip site)
THIN_TOP = 0.025  # metres: a top narrower than this every way is a neck the palm cannot press on
HANDLE_OUT, HANDLE_WIDTH = 1.4, 0.03  # a handle reaches this many times the body's radius out, this thin (m)
MAX_TURN = 1.1  # radians of wrist turn a grasp keeps within where it can (the arm stalls near its joint limits)
BLOCKED_RADIUS = 0.03  # metres about a rim spot whose descent was blocked within which no rim spot is tried again
RETRY_TURN = 0.3  # radians: a retry's grasp keeps its turn within this of the failed one's where it can


@dataclass(frozen=True)
class Grasp:
    turn: float          # yaw (radians) from the current finger axis
    offset: np.ndarray   # grasp point minus the object's position (x, y)
    height: float        # grip-site height minus the object's position
    rim: bool = False    # by the rim of an object too wide to close across (a bowl, a plate)


def narrowest_width(points: np.ndarray) -> float:
    """An object's (or part's) narrowest horizontal extent from its hull points (a moka pot's body, not its handle)."""
    angles = np.linspace(0.0, np.pi, 36, endpoint=False)
    return float(np.ptp(points[:, :2] @ np.stack([np.cos(angles), np.sin(angles)]), axis=0).min())


def handle_grasp(parts: list[np.ndarray], *, centre: np.ndarray, finger_axis: float,
                 rng: np.random.Generator) -> Grasp | None:
    """A grasp across a handle: the tallest of the thin parts that stand out well beyond the object's body (a moka
    pot's handle; a bowl's walls all lie at one radius and stand out of nothing), at its middle, closing across its
    narrow side, high enough that the palm passes over the body. None where the object has no such part."""
    outer = np.array([np.linalg.norm(p[:, :2] - centre[:2], axis=1).max() for p in parts])
    body = np.median(outer)
    angles = np.linspace(0.0, np.pi, 36, endpoint=False)
    along = np.stack([np.cos(angles), np.sin(angles)], 1)
    handles = [p for p, r in zip(parts, outer)
               if r > HANDLE_OUT * body and narrowest_width(p) <= HANDLE_WIDTH and np.ptp(p[:, 2]) >= 0.02]
    if not handles:
        return None
    handle = max(handles, key=lambda p: np.ptp(p[:, 2]))
    widths = np.ptp(handle[:, :2] @ along.T, axis=0)
    k = int(rng.choice(np.flatnonzero(widths <= ROUND * widths.min())))
    spot = handle[:, :2].mean(0)
    rest = np.concatenate([p for p in parts if p is not handle])
    across = np.array([-along[k, 1], along[k, 0]])
    rel = rest[:, :2] - spot
    under_palm = (np.abs(rel @ along[k]) < HAND_FOOTPRINTS[0][0]) & (np.abs(rel @ across) < HAND_FOOTPRINTS[0][1])
    palm_floor = rest[under_palm, 2].max() - HAND_FOOTPRINTS[0][2] + 0.005 if under_palm.any() else -np.inf
    height = max(handle[:, 2].max() - 0.015, handle[:, 2].min() + 0.015, palm_floor)
    if height > handle[:, 2].max() - 0.005:  # the body stands too high over the handle for the palm
        return None
    turn = (angles[k] - finger_axis + np.pi / 2) % np.pi - np.pi / 2
    return Grasp(turn=float(turn), offset=spot - centre[:2], height=float(height - centre[2]))


def choose_grasp(points: np.ndarray, obstacles: np.ndarray, *, centre: np.ndarray, finger_axis: float,
                 rng: np.random.Generator, parts: list[np.ndarray] | None = None,
                 blocked: list[np.ndarray] = (), near: np.ndarray | None = None,
                 prefer_turn: float | None = None) -> Grasp:
    """A grasp of an object with hull corners ``points`` [n, 3] at ``centre`` among ``obstacles`` [m, 3] (the
    other objects' corners). An object the fingers close across is grasped at its centre, across a side it
    fits; a wider one (a bowl) by its rim, closing across the wall. Of the closing directions, those whose hand
    footprints keep clear of taller neighbours; narrow sides first; equally good ones drawn at random. With the
    object's ``parts`` (per collision geom), a wide object with a handle is taken by it (``handle_grasp``).
    ``blocked``: offsets of rim spots whose descent stopped high (a finger on a wall); rim spots within
    ``BLOCKED_RADIUS`` of one are left out while others remain. ``prefer_turn``: a retry's failed turn; of equally
    good grasps, those within ``RETRY_TURN`` of it (modulo pi) where any, in place of ``MAX_TURN``'s rule (the
    wrist, turned for the first grasp, stays where it is: a retry turned the long way round spent 80 steps backing
    off to turn)."""
    angles = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    along = np.stack([np.cos(angles), np.sin(angles)], 1)  # [K, 2] closing directions
    across = np.stack([-along[:, 1], along[:, 0]], 1)
    rel = points[:, :2] - centre[:2]
    widths = np.ptp(rel @ along.T, axis=0)
    top, bottom = points[:, 2].max(), points[:, 2].min()
    rim = bool(widths.min() > GRASP_WIDTH)
    if not rim:
        spots = np.zeros((len(angles), 2))
        depth = min(GRASP_DEPTH, 0.4 * (top - bottom))
        cap = rel[points[:, 2] > top - 0.01]
        if np.ptp(cap @ along.T, axis=0).max() < THIN_TOP:  # a bottle's neck: the palm would slide off its top
            depth = min(depth, PALM_REACH)
        height, fits = max(top - depth, bottom + 0.01), widths <= GRASP_WIDTH
    else:  # by a handle (given the object's parts), or by the rim, in from its outer edge
        handle = handle_grasp(parts, centre=centre, finger_axis=finger_axis, rng=rng) if parts else None
        if handle is not None:
            return handle
        spots = along * ((rel @ along.T).max(0) - RIM_INSET)[:, None]
        height = max(top - RIM_DEPTH, bottom + LOW_RIM * (top - bottom))  # a plate: above the table, not on it
        fits, widths = np.ones(len(angles), bool), np.zeros(len(angles))
        if near is not None and (spots @ near >= 0).any():  # the rim's side toward ``near`` (a unit vector)
            fits &= spots @ near >= 0
        if len(blocked):
            free = np.linalg.norm(spots[:, None] - np.asarray(blocked)[None], axis=-1).min(1) > BLOCKED_RADIUS
            fits = fits & free if (fits & free).any() else fits  # on ``near``'s side still
    clearance = np.full(len(angles), np.inf)
    for half_length, half_width, rise in HAND_FOOTPRINTS:
        high = obstacles[obstacles[:, 2] > height + rise, :2] - centre[:2]
        if len(high):
            near = high[:, None, :] - spots[None]  # [m, K, 2]
            outside = np.maximum(np.abs((near * along).sum(-1)) - half_length,
                                 np.abs((near * across).sum(-1)) - half_width)
            clearance = np.minimum(clearance, outside.min(0))
    turns = (angles - finger_axis + np.pi / 2) % np.pi - np.pi / 2  # fingers close along a line: modulo pi
    clear = fits & (clearance >= CLEARANCE)
    if not clear.any():  # no clear grasp: the most clearance among those that fit
        clear = fits & (clearance >= clearance[fits].max())
    best = clear & (widths <= ROUND * widths[clear].min())
    easy_turn = np.abs(turns) <= MAX_TURN  # of equally good grasps, those the wrist turns to easily; on a retry
    if prefer_turn is not None:            # those near the turn it holds (it got there)
        easy_turn = np.abs((turns - prefer_turn + np.pi / 2) % np.pi - np.pi / 2) <= RETRY_TURN
    if (best & easy_turn).any():
        best &= easy_turn
    k = int(rng.choice(np.flatnonzero(best)))
    return Grasp(turn=float(turns[k]), offset=spots[k], height=float(height - centre[2]),
                 rim=rim)
