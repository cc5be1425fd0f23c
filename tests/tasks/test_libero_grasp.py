"""The LIBERO demonstrator's grasp choice on constructed shapes (no simulator)."""
import numpy as np

from corde_rl.tasks.libero.grasping import GRASP_WIDTH, HAND_FOOTPRINTS, RIM_INSET, choose_grasp
from corde_rl.tasks.libero.scene import box_points


def box(centre, half):
    """Points over an axis-aligned box (as ``Scene.entity_points`` gives them)."""
    return np.asarray(centre) + box_points(np.asarray(half, dtype=float))


def closing_angle(grasp, finger_axis):
    return (finger_axis + grasp.turn) % np.pi


def test_a_long_box_is_grasped_across_its_narrow_side_from_any_finger_axis():
    cheese = box([0, 0, 0.01], [0.045, 0.02, 0.01])  # 9 cm along x, 4 cm along y
    for finger_axis in (0.0, 0.3, np.pi / 2, -1.2):
        g = choose_grasp(cheese, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=finger_axis,
                         rng=np.random.default_rng(0))
        assert abs(np.sin(closing_angle(g, finger_axis))) > 0.99  # closes along y
        assert -np.pi / 2 <= g.turn < np.pi / 2 and np.allclose(g.offset, 0)
        assert np.isclose(g.height, 0.012)  # 40% of its 2 cm height below its top


def test_a_tall_neighbour_turns_the_hand_away_and_a_round_object_allows_many_yaws():
    can = np.concatenate([box([0.025 * np.cos(a), 0.025 * np.sin(a), 0.04], [0.002, 0.002, 0.04])
                          for a in np.linspace(0, 2 * np.pi, 36, endpoint=False)])  # round: fits the fingers any way
    yaws = {round(closing_angle(choose_grasp(can, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0,
                                             rng=np.random.default_rng(s)), 0.0), 3) for s in range(20)}
    assert len(yaws) > 3  # equally good yaws drawn at random
    neighbour = box([0, 0.09, 0.06], [0.02, 0.02, 0.06])  # a tall bottle 9 cm away along +y
    for s in range(10):
        g = choose_grasp(can, neighbour, centre=np.zeros(3), finger_axis=0.0, rng=np.random.default_rng(s))
        assert abs(np.cos(closing_angle(g, 0.0) - np.pi / 2)) < 0.5  # the palm's long axis points away from it


def test_a_wide_bowl_is_grasped_by_its_rim_away_from_a_neighbour():
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.concatenate([box([0.05 * np.cos(a), 0.05 * np.sin(a), 0.025], [0.004, 0.004, 0.025]) for a in angles])
    assert np.ptp(ring[:, 0]) > GRASP_WIDTH
    wall = box([-0.12, 0, 0.1], [0.02, 0.1, 0.1])  # a tall wall on the -x side
    for s in range(10):
        g = choose_grasp(ring, wall, centre=np.zeros(3), finger_axis=0.0, rng=np.random.default_rng(s))
        assert np.isclose(np.linalg.norm(g.offset), 0.054 - RIM_INSET, atol=0.004)  # on the rim
        assert g.offset[0] > -0.03  # never the side facing the wall (the palm would hit it)
        radial = np.arctan2(g.offset[1], g.offset[0])
        assert abs(np.sin(closing_angle(g, 0.0) - radial)) < 0.1  # closing across the wall of the rim


def test_a_rim_spot_whose_descent_was_blocked_is_not_tried_again():
    from corde_rl.tasks.libero.grasping import BLOCKED_RADIUS

    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.concatenate([box([0.05 * np.cos(a), 0.05 * np.sin(a), 0.025], [0.004, 0.004, 0.025]) for a in angles])
    first = choose_grasp(ring, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0, rng=np.random.default_rng(0))
    assert first.rim
    for s in range(20):
        g = choose_grasp(ring, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0, rng=np.random.default_rng(s),
                         blocked=[first.offset])
        assert g.rim and np.linalg.norm(g.offset - first.offset) > BLOCKED_RADIUS
    everywhere = [0.046 * np.array([np.cos(a), np.sin(a)]) for a in angles]  # every side blocked: one still comes
    assert choose_grasp(ring, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0, rng=np.random.default_rng(0),
                        blocked=everywhere).rim
    narrow = box([0, 0, 0.01], [0.045, 0.02, 0.01])
    assert not choose_grasp(narrow, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0,
                            rng=np.random.default_rng(0)).rim


def test_a_bottle_is_grasped_by_its_neck_within_the_palms_reach_of_its_top():
    """A thin top (a neck) is taken just below it: deeper, the palm would land on the top and slide off; a wide
    top of the same height is taken 5 cm down (the palm may rest on it)."""
    from corde_rl.tasks.libero.grasping import GRASP_DEPTH, PALM_REACH

    body = box([0, 0, 0.03], [0.02, 0.02, 0.03])
    neck = box([0, 0, 0.11], [0.005, 0.005, 0.05])  # 1 cm thick, top at 16 cm
    bottle = np.concatenate([body, neck])
    g = choose_grasp(bottle, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0, rng=np.random.default_rng(0))
    assert np.isclose(g.height, 0.16 - PALM_REACH)
    can = box([0, 0, 0.08], [0.02, 0.02, 0.08])
    g = choose_grasp(can, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0, rng=np.random.default_rng(0))
    assert np.isclose(g.height, 0.16 - GRASP_DEPTH)


def test_a_pot_too_wide_for_the_fingers_is_taken_by_its_handle_and_a_bowl_by_its_rim():
    """A moka pot (a 7.6 cm body of wall parts, a thin handle standing out on one side) is grasped across the
    handle, at its middle, high enough for the palm to pass over the body; a bowl's parts are all walls at one
    radius: no handle, so its rim."""
    walls = [box([0.038 * np.cos(a), 0.038 * np.sin(a), 0.07], [0.006, 0.006, 0.07])
             for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)]
    handle = box([0.0, -0.065, 0.10], [0.006, 0.015, 0.04])  # 1.2 cm thick along x, 8 cm tall, top at 14 cm
    pot = walls + [handle]
    g = choose_grasp(np.concatenate(pot), np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.3,
                     rng=np.random.default_rng(0), parts=pot)
    assert np.allclose(g.offset, [0.0, -0.065], atol=1e-9)
    assert abs(np.cos(closing_angle(g, 0.3))) > 0.99  # closes along x, across the handle's 1.2 cm
    assert np.isclose(g.height, 0.125)  # 1.5 cm below the handle's top
    assert g.height + HAND_FOOTPRINTS[0][2] > 0.14  # the palm above the body's top
    low = box([0.0, -0.065, 0.05], [0.006, 0.015, 0.03])  # a handle whose top is 6 cm below the body's
    g = choose_grasp(np.concatenate(walls + [low]), np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.3,
                     rng=np.random.default_rng(0), parts=walls + [low])
    assert not np.allclose(g.offset, [0.0, -0.065])  # out of the palm's reach: by the rim instead
    bowl = [box([0.05 * np.cos(a), 0.05 * np.sin(a), 0.025], [0.004, 0.004, 0.025])
            for a in np.linspace(0, 2 * np.pi, 24, endpoint=False)]
    g = choose_grasp(np.concatenate(bowl), np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0,
                     rng=np.random.default_rng(0), parts=bowl)
    assert np.isclose(np.linalg.norm(g.offset), 0.054 - RIM_INSET, atol=0.004)


def test_a_retry_keeps_the_wrist_near_the_failed_grasps_turn_modulo_pi():
    from corde_rl.tasks.libero.grasping import RETRY_TURN

    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.concatenate([box([0.05 * np.cos(a), 0.05 * np.sin(a), 0.025], [0.004, 0.004, 0.025]) for a in angles])
    free = [choose_grasp(ring, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0,
                         rng=np.random.default_rng(s)).turn for s in range(30)]
    assert np.ptp(free) > 2 * RETRY_TURN  # without a preference a round rim allows turns far apart
    for failed in (-1.0, 0.2, 1.4):
        for s in range(15):
            g = choose_grasp(ring, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0,
                             rng=np.random.default_rng(s), prefer_turn=failed)
            gap = abs((g.turn - failed + np.pi / 2) % np.pi - np.pi / 2)  # the fingers close along a line
            assert gap <= RETRY_TURN + 1e-9
            radial = np.arctan2(g.offset[1], g.offset[0])
            assert abs(np.sin(closing_angle(g, 0.0) - radial)) < 0.1  # still across the rim's wall


def test_a_retry_preference_gives_way_where_no_grasp_near_it_fits():
    cheese = box([0, 0, 0.01], [0.045, 0.02, 0.01])  # closes along y only
    g = choose_grasp(cheese, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0, rng=np.random.default_rng(0),
                     prefer_turn=0.0)  # along x: too wide for the fingers
    assert abs(np.sin(closing_angle(g, 0.0))) > 0.99


def test_a_blocked_rim_spot_is_left_out_on_the_side_asked_for():
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.concatenate([box([0.05 * np.cos(a), 0.05 * np.sin(a), 0.025], [0.004, 0.004, 0.025]) for a in angles])
    front = np.array([0.0, -1.0])
    blocked = [np.array([0.0, -0.046])]  # the front-most spot
    for s in range(20):
        g = choose_grasp(ring, np.zeros((0, 3)), centre=np.zeros(3), finger_axis=0.0, rng=np.random.default_rng(s),
                         near=front, blocked=blocked)
        assert g.offset @ front >= 0  # still the front half (the far side jams the hand under a cabinet)
        assert np.linalg.norm(g.offset - blocked[0]) > 0.03
