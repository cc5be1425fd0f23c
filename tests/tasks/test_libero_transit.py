"""The LIBERO demonstrator's way between two points: what a path must pass over, and the waypoints around it."""
import numpy as np

from corde_rl.tasks.libero.control import FAR_OUT, RELEASE_LIMIT, TRANSIT_MARGIN, let_go, path_clearance, transit
from corde_rl.tasks.libero.scene import box_points

HOME = np.array([-0.2, 0.0, 1.18])


def box(centre, half):
    return np.asarray(centre, float) + box_points(np.asarray(half, dtype=float))


def test_path_clearance_counts_only_what_stands_near_the_segment():
    wall = box([0.0, 0.0, 1.05], [0.02, 0.1, 0.05])  # top at 1.10, across the x axis at x = 0
    start, end = np.array([-0.3, 0.0, 1.0]), np.array([0.3, 0.0, 1.0])
    assert np.isclose(path_clearance(wall, start, end), 1.10)
    assert path_clearance(wall, start, np.array([-0.15, 0.0, 1.0])) == -np.inf  # stops 13 cm short of it
    assert path_clearance(wall, start + [0, 0.3, 0], end + [0, 0.3, 0]) == -np.inf  # passes 20 cm beside it
    assert np.isclose(path_clearance(wall, np.zeros(3), np.zeros(3)), 1.10)  # a point: what is above it


def test_transit_goes_straight_when_clear_and_up_over_across_and_down_when_not():
    goal = np.array([0.2, 0.0, 0.98])
    low = box([0.2, 0.3, 0.9], [0.05, 0.05, 0.02])  # off the path
    eef = np.array([-0.1, 0.0, 1.0])
    assert np.allclose(transit(eef, goal, low, HOME), goal)
    wall = box([0.05, 0.0, 1.05], [0.02, 0.1, 0.05])  # top at 1.10, between the hand and the goal
    safe = 1.10 + TRANSIT_MARGIN
    up = transit(eef, goal, wall, HOME)  # near home: rises in place first
    assert np.allclose(up[:2], eef[:2]) and np.isclose(up[2], safe)
    across = transit(np.r_[eef[:2], safe], goal, wall, HOME)
    assert np.allclose(across, [goal[0], goal[1], safe])
    over = np.array([0.17, 0.0, safe])  # within 3 cm of the goal (seen from above): straight down
    assert np.allclose(transit(over, goal, wall, HOME), goal)


def test_a_low_hand_far_out_heads_home_at_its_height_before_rising():
    goal = np.array([-0.1, 0.0, 0.98])
    drawer = box([0.1, 0.0, 1.07], [0.1, 0.08, 0.04])  # top at 1.11, under and beside the hand
    eef = np.array([0.05, 0.17, 1.09])
    assert np.linalg.norm(eef[:2] - HOME[:2]) > FAR_OUT
    waypoint = transit(eef, goal, drawer, HOME)
    assert np.allclose(waypoint, [HOME[0], HOME[1], eef[2]])


def test_a_release_waits_until_the_fingers_have_opened():
    """The fingers lag the open command: a release lasts until their gap has grown 1 cm past the grip's, or nearly to
    the open hand's for a wide object, never under 7 steps and at most RELEASE_LIMIT."""
    held, wide_open = 0.054, 0.08  # a carton 5.4 cm across
    assert not let_go(0.054, held, wide_open, steps=7)   # still closed on it
    assert not let_go(0.078, held, wide_open, steps=5)   # open, but too soon
    assert let_go(0.065, held, wide_open, steps=7)
    assert not let_go(0.074, 0.075, wide_open, steps=9) and let_go(0.0775, 0.075, wide_open, steps=9)  # 7.5 cm wide
    assert let_go(held, held, wide_open, steps=RELEASE_LIMIT + 1)  # it gives up waiting
