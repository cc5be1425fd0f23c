"""LIBERO in the task layer (needs the [libero] extra, which scripts/setup.sh and CI install)."""
import numpy as np
import pytest
import torch

pytest.importorskip("libero.libero", reason="LIBERO is not installed (pip install -e '.[libero]')")

from torchrl.envs.utils import check_env_specs  # noqa: E402

from corde_rl.tasks import get_task  # noqa: E402
from corde_rl.tasks.libero import ENTITY_SLOTS, JOINT_SLOTS, TASK_NAMES  # noqa: E402
from corde_rl.tasks.libero.control import hold_orientation  # noqa: E402
from corde_rl.tasks.libero.demonstrator import (DEMO_DEFAULTS, MAX_REGRASPS, PickPlace, Style,  # noqa: E402
                                                run_episode, start_seed)
from corde_rl.tasks.libero.scene import Scene, feature_dim  # noqa: E402
from corde_rl.tasks.libero.suites import HORIZONS, N_INIT_STATES, NEIGHBOUR_SLOTS, suite_tasks  # noqa: E402


@pytest.fixture(scope="module")
def env():
    """LIBERO-Object, 12 rows: tasks 0, 1 twice each (rows 0 / 10 and 1 / 11), the others once."""
    e = get_task("libero_object", max_steps=5).make_env(12, seed=0)
    yield e
    e.close()


@pytest.fixture(scope="module")
def scene():
    s = Scene(suite_tasks("libero_object")[0], entity_slots=ENTITY_SLOTS["libero_object"],
              joint_slots=JOINT_SLOTS["libero_object"])
    yield s
    s.close()


@pytest.mark.parametrize("suite", TASK_NAMES)
def test_every_goal_fits_its_suites_observation_and_each_task_has_50_starts(suite):
    tasks = suite_tasks(suite)
    assert len(tasks) == 10
    for spec in tasks:
        entities = {name for pred in spec.goal for name in pred[1:]}
        assert 1 <= len(entities) <= ENTITY_SLOTS[suite], spec.goal
        assert spec.init_states().shape[0] == N_INIT_STATES
    assert get_task(suite).obs_dim == 9 + 7 * (ENTITY_SLOTS[suite] + NEIGHBOUR_SLOTS[suite]) + JOINT_SLOTS[suite] + 10


def test_features_hold_the_nearest_bystanders_poses():
    """The neighbour slots (none by default; 3 here): the movable objects outside the goal, nearest the object
    to pick first, each slot the object's own pose; moving a far one next to the target brings it into the first
    slot."""
    slots = 3
    scene = Scene(suite_tasks("libero_object")[0], entity_slots=ENTITY_SLOTS["libero_object"],
                  joint_slots=JOINT_SLOTS["libero_object"], neighbour_slots=slots)
    scene.reset_to(suite_tasks("libero_object")[0].init_states()[0])
    target = scene.entity_pose(scene.entities[0])[0]
    far = lambda: sorted(scene.bystanders, key=lambda n: -np.linalg.norm(scene.entity_pose(n)[0][:2] - target[:2]))  # noqa: E731
    names = scene.neighbours()
    dists = [np.linalg.norm(scene.entity_pose(n)[0][:2] - target[:2]) for n in scene.bystanders]
    assert len(names) == slots and sorted(dists)[:slots] == [
        np.linalg.norm(scene.entity_pose(n)[0][:2] - target[:2]) for n in names]
    start = 9 + 7 * ENTITY_SLOTS["libero_object"]
    assert scene.features().shape == (feature_dim(ENTITY_SLOTS["libero_object"], 0, slots),)
    for slot, name in zip(scene.features()[start:start + 7 * slots].reshape(slots, 7), names):
        assert np.allclose(slot, np.concatenate(scene.entity_pose(name)))
    moved = far()[0]
    address = scene.model.joint(scene.inner.objects_dict[moved].joints[-1]).qposadr[0]
    scene.data.qpos[address:address + 2] = target[:2] + [0.0, 0.06]
    scene._mujoco.mj_forward(scene.model, scene.data)
    assert scene.neighbours()[0] == moved and moved not in names
    scene.close()


def test_specs_task_ids_and_fixed_starts(env):
    check_env_specs(env)
    env.set_seed(0)
    td = env.reset()
    assert td["task_id"].tolist() == [i % 10 for i in range(12)]
    assert td["init_state"].tolist() == [i // 10 for i in range(12)]  # row i: state i // 10 of task i % 10
    one_hot = td["observation"][:, -10:]
    assert torch.equal(one_hot.argmax(-1), td["task_id"]) and torch.equal(one_hot.sum(-1), torch.ones(12))
    # the row holds LIBERO's own initial state: the arm and objects where the state file puts them
    scene = env.scenes[0]
    scene.restore(env.rows[10])
    assert np.allclose(scene.env.get_sim_state()[1:], suite_tasks("libero_object")[0].init_states()[1][1:], atol=1e-6)


def test_a_block_of_rows_continues_the_evaluations_enumeration_of_starts(env):
    """Evaluation in blocks (one after another, or one per worker): the block from episode 10 runs the tasks and
    fixed starts that rows 10 and 11 of one whole env run, so the blocks together cover the 50 starts."""
    block = get_task("libero_object", max_steps=5).make_env(2, seed=0, first_row=10)
    env.set_seed(0)  # restarts its rows' enumeration
    td, whole = block.reset(), env.reset()
    assert td["task_id"].tolist() == whole["task_id"][10:].tolist() == [0, 1]
    assert td["init_state"].tolist() == whole["init_state"][10:].tolist() == [1, 1]
    block.close()


def test_rows_sharing_a_simulator_step_as_if_alone(env):
    """Rows 0 and 10 (task 0, states 0 and 1) interleaved in one scene = each row's episode stepped alone
    from the same start: a row's snapshot holds everything its next steps depend on."""
    actions = np.random.default_rng(0).uniform(-1, 1, (4, 12, 7)).astype(np.float32)  # < max_steps: no row ends
    env.set_seed(0)
    td = env.reset()
    starts = {row: env.rows[row] for row in (0, 10)}
    together = []
    for a in actions:
        td = env.step(td.set("action", torch.as_tensor(a)))
        together.append(td["next", "observation"][[0, 10], :-10].numpy())
        td = td["next"]
    together = np.array(together)
    scene = env.scenes[0]
    for column, row in enumerate((0, 10)):
        scene.restore(starts[row])
        alone = []
        for a in actions:
            scene.step(a[row])
            alone.append(scene.features())
        assert np.abs(np.array(alone) - together[:, column]).max() < 1e-5
    assert np.abs(together[:, 0] - together[:, 1]).max() > 1e-2  # two different episodes


def test_an_evaluation_row_plays_one_episode_and_is_not_simulated_after_it(env, monkeypatch):
    """Eval split: once a row's episode has ended, a partial reset leaves it as it ended and its scene is not
    stepped for it again; a full reset starts every row anew. The demos split resets such a row as usual."""
    env.set_seed(0)
    td = env.reset()
    for _ in range(5):
        td = env.step(td.set("action", torch.zeros(12, 7)))["next"]
    assert td["done"].all()
    ended = {row: env.rows[row] for row in range(12)}
    mask = torch.zeros(12, 1, dtype=torch.bool)
    mask[:3] = True
    after = env.reset(td.clone().set("_reset", mask))
    assert env.held[:3].all() and not env.held[3:].any() and (env.steps[:3] == 5).all()
    stepped = []
    for scene in env.scenes.values():
        monkeypatch.setattr(scene, "step", lambda action, index=scene.spec.index: stepped.append(index))
    out = env.step(after.set("action", torch.ones(12, 7)))["next"]
    monkeypatch.undo()
    assert stepped == [] and all(env.rows[r] is ended[r] for r in range(3))
    assert not out["done"][:3].any()
    env.reset()
    assert not env.held.any() and (env.steps == 0).all()
    demos = get_task("libero_object", max_steps=2).make_env(1, seed=0, split="demos")
    td = demos.reset()
    for _ in range(2):
        td = demos.step(td.set("action", torch.zeros(1, 7)))["next"]
    demos.reset(td.clone().set("_reset", torch.ones(1, 1, dtype=torch.bool)))
    assert not demos.held.any() and demos.steps[0] == 0 and demos.episodes[0] == 2
    demos.close()


def test_partial_flags_a_truncated_episode_with_some_goal_predicates_true(env, monkeypatch):
    """``partial`` is set only at truncation and only where some of the goal's predicates hold then (rows of
    task 1 here, by a stand-in predicate check); success terminates without it. Evaluation reports it as a
    rate (``partial_rate``) through the task's failure keys."""
    from corde_rl.tasks.libero.scene import Scene as SceneClass

    assert "partial" in get_task("libero_10").failure_keys
    monkeypatch.setattr(SceneClass, "goal_status", lambda self: [self.spec.index == 1, False])
    env.set_seed(0)
    td = env.reset()
    flags = []
    for _ in range(5):
        td = env.step(td.set("action", torch.zeros(12, 7)))["next"]
        flags.append(td["partial"].reshape(-1).clone())
    assert td["truncated"].all() and not td["success"].any()
    assert not torch.stack(flags[:4]).any()
    assert flags[4].tolist() == [int(t) == 1 for t in env.task_id]


def test_sampled_starts_evaluate_from_the_placement_sampler():
    """``env.sampled_starts=true``: evaluation rows start where the placement sampler puts the objects (no fixed
    state's index), the same for a seed (to the settling's rounding), another for another seed, none at a fixed
    start's placement."""
    task = get_task("libero_object", max_steps=5, sampled_starts=True)
    env = task.make_env(2, seed=0)
    env.set_seed(0)
    env.reset()
    assert (env.init_index == -1).all()
    scene = env.scenes[0]
    scene.restore(env.rows[0])
    placed = scene.placement().copy()
    env.set_seed(0)
    env.reset()
    scene.restore(env.rows[0])
    np.testing.assert_allclose(scene.placement(), placed, rtol=0, atol=1e-6)  # the settling: to rounding
    env.set_seed(1)
    env.reset()
    scene.restore(env.rows[0])
    assert np.abs(scene.placement() - placed).max() > 1e-3
    for state in scene.spec.init_states()[:50]:
        scene.set_flat_state(state)
        assert np.abs(scene.placement() - placed).max() > 1e-3
    env.close()
    with pytest.raises(ValueError, match="sampled_starts"):
        get_task("libero_object", sampled_starts="yes")


def test_a_sampled_start_holds_the_robot_as_liberos_recorded_starts_do(scene):
    """Fingers at the gripper's reset opening (LIBERO's starts: 0.0208 m each), no joint velocity, the
    gripper's command at zero, and the arm's joints spread around robosuite's reset pose as LIBERO's recorded
    starts spread (0.018-0.021 rad per joint over task 0's 50)."""
    robot = scene.robot
    recorded = []
    for state in suite_tasks("libero_object")[0].init_states():
        scene.set_flat_state(state)
        recorded.append(scene.data.qpos[robot._ref_joint_pos_indexes].copy())
        libero_fingers = scene.data.qpos[robot._ref_gripper_joint_pos_indexes].copy()
    arms = []
    for seed in range(40):
        scene.reset_sampled(seed)
        np.testing.assert_allclose(scene.data.qpos[robot._ref_gripper_joint_pos_indexes], libero_fingers, atol=1e-6)
        assert np.abs(scene.data.qvel[robot._ref_joint_vel_indexes]).max() == 0.0
        assert not np.any(robot.gripper.current_action)
        arms.append(scene.data.qpos[robot._ref_joint_pos_indexes].copy())
    arms, recorded = np.array(arms), np.array(recorded)
    assert np.abs(arms.mean(0) - np.asarray(robot.init_qpos)).max() < 0.012
    assert np.all((arms.std(0) > 0.5 * recorded.std(0)) & (arms.std(0) < 1.6 * recorded.std(0)))


def test_truncation_is_not_termination_and_success_terminates(env, scene):
    env.set_seed(0)
    td = env.reset()
    for _ in range(5):
        td = env.step(td.set("action", torch.zeros(12, 7)))["next"]
    assert td["truncated"].all() and not td["terminated"].any() and td["done"].all()
    # a constructed success: the soup can inside the basket; and a failure: on the table beside it
    scene.reset_to(suite_tasks("libero_object")[0].init_states()[0])
    obj, dest = scene.entities
    basket, _ = scene.entity_pose(dest)
    assert not scene.success()
    joint = scene.inner.get_object(obj).joints[-1]
    for place, expected in ((basket + np.array([0.0, 0.0, 0.02]), True), (basket + np.array([0.3, 0.0, 0.0]), False)):
        qpos = scene.inner.sim.data.get_joint_qpos(joint).copy()
        qpos[:3] = place
        scene.inner.sim.data.set_joint_qpos(joint, qpos)
        scene.inner.sim.forward()
        assert scene.success() is expected


def test_demonstration_starts_never_coincide_with_the_evaluation_starts(scene):
    fixed = []
    for state in suite_tasks("libero_object")[0].init_states()[:10]:
        scene.reset_to(state)
        fixed.append(scene.placement())
    for seed in range(3):
        scene.reset_sampled(10_000 + seed)
        sampled = scene.placement()
        assert min(np.abs(sampled - f).max() for f in fixed) > 1e-3


def test_scripted_pick_and_place_succeeds(scene):
    wins = 0
    for k in range(2):
        scene.reset_sampled(2000 + k)
        episode = run_episode(scene, np.random.default_rng(k), max_steps=280, cfg=DEMO_DEFAULTS)
        wins += episode["success"]
        assert episode["features"].shape == (episode["steps"], 9 + 7 * (2 + NEIGHBOUR_SLOTS["libero_object"]))
        assert np.isfinite(episode["features"]).all()
        assert (np.diff(episode["phase"]) >= 0).all()  # stages only advance
    assert wins == 2


def test_trimmed_observables_leave_the_simulation_bit_identical():
    """A scene without the observables it never reads (``lean``, the default) steps as robosuite's full one
    (both new: a soft reset keeps a trace of earlier episodes, at 1e-12)."""
    scenes = [Scene(suite_tasks("libero_object")[0], entity_slots=ENTITY_SLOTS["libero_object"],
                    joint_slots=JOINT_SLOTS["libero_object"], lean=lean) for lean in (False, True)]
    episodes = []
    for s in scenes:
        s.reset_sampled(2000)
        episodes.append(run_episode(s, np.random.default_rng(0), max_steps=60, cfg=DEMO_DEFAULTS))
        s.close()
    assert len(scenes[0].inner._observables) > len(scenes[1].inner._observables) == 4
    for key in ("features", "action", "sim_state", "phase"):
        np.testing.assert_array_equal(episodes[0][key], episodes[1][key], err_msg=key)


def test_a_grasp_that_closes_on_nothing_opens_and_tries_again(scene):
    """Fingers that close on air (or lose the object as it lifts) send the pick back to its approach, the grasp chosen
    anew, at most MAX_REGRASPS times; then it goes on."""
    scene.reset_sampled(2100)
    start = scene.robot_state()
    assert np.isclose(scene.open_gap(), 0.08)  # the Panda's fingers, 4 cm each
    pick = PickPlace(scene, "alphabet_soup_1", destination="basket_1_contain_region",
                     style=Style.draw(np.random.default_rng(0), DEMO_DEFAULTS), down=start[3:7], home=start[:3])
    tries = []
    for _ in range(MAX_REGRASPS + 1):
        pick.orientation(scene.robot_state()[3:7])
        pick.stage = pick.stages.index("grasp")  # closing high above the table, with nothing between the fingers
        for _ in range(40):
            state = scene.robot_state()
            action = np.zeros(7)
            action[3:6] = hold_orientation(state[3:7], pick.orientation(state[3:7]))
            action[:3], action[6] = pick.act(state[:3])
            scene.step(action)
            if pick.stages[pick.stage] != "grasp":
                break
        tries.append((pick.stages[pick.stage], pick.regrasps, action[6]))
    assert tries[:MAX_REGRASPS] == [("approach", k + 1, -1.0) for k in range(MAX_REGRASPS)]
    assert tries[-1][0] == "lift" and tries[-1][1] == MAX_REGRASPS


def test_an_object_lost_on_the_way_is_grasped_again_near_the_wrists_turn(scene):
    """Fingers that close fully while carrying (the object slipped out on the way) send the pick back to its
    approach, and the retry's grasp keeps the wrist within RETRY_TURN of the failed grasp's turn (modulo pi)."""
    from corde_rl.tasks.libero.grasping import RETRY_TURN

    scene.reset_sampled(2101)
    start = scene.robot_state()
    pick = PickPlace(scene, "alphabet_soup_1", destination="basket_1_contain_region",
                     style=Style.draw(np.random.default_rng(1), DEMO_DEFAULTS), down=start[3:7], home=start[:3])
    pick.orientation(start[3:7])
    failed = pick.grasp.turn
    for _ in range(15):  # the fingers close on air, high over the table
        scene.step(np.r_[np.zeros(6), 1.0])
    pick.stage, pick.lift_z, pick.held, pick.release_z = pick.stages.index("carry"), start[2], np.zeros(2), start[2]
    _, grip = pick.act(scene.robot_state()[:3])
    assert (pick.stages[pick.stage], pick.regrasps, grip) == ("approach", 1, -1.0)
    pick.orientation(scene.robot_state()[3:7])
    assert abs((pick.grasp.turn - failed + np.pi / 2) % np.pi - np.pi / 2) <= RETRY_TURN + 1e-9


def test_a_carton_let_go_off_centre_stays_in_the_basket():
    """The milk carton, grasped 1.4 cm off its centre with the palm on its ridge: a hand that rose as soon as it
    was told to open carried the carton up on one fingertip (this start failed so before the release waited for the
    fingers and the open hand centred over the carton)."""
    spec = suite_tasks("libero_object")[7]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_object"], joint_slots=JOINT_SLOTS["libero_object"])
    scene.reset_sampled(start_seed(0, 7, 15))
    episode = run_episode(scene, np.random.default_rng([0, 7, 15]), max_steps=280, cfg=DEMO_DEFAULTS)
    assert episode["success"]
    scene.close()


def test_a_sampled_start_is_at_rest():
    """LIBERO's sampler drops the bowl "on the cookie box" from 16 cm above it; a sampled start lets it land first."""
    spec = suite_tasks("libero_spatial")[3]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_spatial"], joint_slots=JOINT_SLOTS["libero_spatial"])
    scene.reset_sampled(100)
    assert scene.fastest_object() < 0.01
    bowl_bottom, box_top = scene.entity_points("akita_black_bowl_1")[:, 2].min(), scene.entity_points("cookies_1")[:, 2].max()
    assert abs(bowl_bottom - box_top) < 0.005
    scene.close()


def test_libero_hdf5_layout_round_trip(scene, tmp_path):
    """Scripted demos -> LIBERO's files (data/demo_i/actions, states, obs/*) -> demos whose observations are
    rebuilt from the recorded states: the same observations, actions and task."""
    import h5py

    from corde_rl.data.dataset import demos_to_tensordict
    from corde_rl.tasks.libero.hdf5 import read_libero_hdf5, write_libero_hdf5

    demos = []
    for k in range(2):
        scene.reset_sampled(3000 + k)
        ep = run_episode(scene, np.random.default_rng(k), max_steps=30, cfg=DEMO_DEFAULTS)
        obs = np.concatenate([ep["features"], np.repeat(np.eye(10)[[0]], ep["steps"], 0)], 1).astype(np.float32)
        demos.append({"observation": obs, "action": ep["action"], "phase": ep["phase"], "sim_state": ep["sim_state"],
                      "task": 0})
    dataset = demos_to_tensordict(demos)
    (path,) = write_libero_hdf5(dataset, tmp_path / "libero_object", "libero_object")
    assert path.name == suite_tasks("libero_object")[0].name + "_demo.hdf5"
    with h5py.File(path) as f:
        demo = f["data/demo_1"]
        assert demo["states"].shape == demos[1]["sim_state"].shape and demo["actions"].shape == (30, 7)
        assert {"ee_pos", "ee_ori", "ee_states", "gripper_states", "joint_states"} <= set(demo["obs"])
        assert "alphabet soup" in f["data"].attrs["problem_info"] and demo["robot_states"].shape == (30, 9)
    back = read_libero_hdf5(path.parent, "libero_object")  # a folder of the suite's files
    assert [d["task"] for d in back] == [0, 0]
    for mine, theirs in zip(demos, back):
        assert np.abs(mine["observation"][0] - theirs["observation"][0]).max() < 1e-6  # the start: exact
        # later steps: live positions are computed before a step's last integration, rebuilt ones after it
        assert np.abs(mine["observation"] - theirs["observation"]).max() < 5e-3
        assert np.array_equal(mine["action"], theirs["action"])
    td = get_task("libero_object").read_hdf5(path.parent, None)  # what data.hdf5=FOLDER trains on
    assert td["observation"].shape == (60, get_task("libero_object").obs_dim) == (60, 9 + 7 * (2 + NEIGHBOUR_SLOTS["libero_object"]) + 10)
    assert td["meta", "task"].unique().tolist() == [0]
    with pytest.raises(ValueError, match="hdf5_obs_keys"):
        get_task("libero_object").read_hdf5(path, ["ee_pos"])
    # a file of another scene (a state of the wrong size) and one without states: named, not misread
    with h5py.File(path, "a") as f:
        states = f["data/demo_0/states"][()]
        del f["data/demo_0/states"]
        f["data/demo_0/states"] = states[:, :-3]
    with pytest.raises(ValueError, match=r"demo_0: .*a state of shape \[\d+\]"):
        read_libero_hdf5(path, "libero_object")
    with h5py.File(path, "a") as f:
        del f["data/demo_0/states"]
    with pytest.raises(ValueError, match=r"demo_0 lacks \['states'\]"):
        read_libero_hdf5(path, "libero_object")
    with pytest.raises(ValueError, match="holds none of libero_spatial's tasks"):
        read_libero_hdf5(path, "libero_spatial")


def test_objects_on_a_fixture_region_start_where_the_fixed_starts_put_them():
    """LIBERO's sampler misplaces the bowl "on the stove" by the stove's position; sampled starts put it on the
    stove's cook region, within the sampler's range of where the fixed starts have it."""
    spec = suite_tasks("libero_spatial")[7]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_spatial"], joint_slots=JOINT_SLOTS["libero_spatial"])
    scene.reset_to(spec.init_states()[0])
    scene.settle()  # the fixed start holds the bowl 8 cm above the stove until the simulation runs
    fixed = scene.entity_pose("akita_black_bowl_1")[0]
    for seed in range(2):
        scene.reset_sampled(seed)
        sampled = scene.entity_pose("akita_black_bowl_1")[0]
        assert np.abs(sampled[:2] - fixed[:2]).max() < 0.08 and abs(sampled[2] - fixed[2]) < 2e-3  # settled
    scene.close()


def recorded_episode(scene, suite: str, task: int, seed: int, k: int, cls, method: str, record) -> dict:
    """One scripted episode from the scene's current start (sampled start ``k``) with ``cls.method`` wrapped to
    hand its arguments to ``record`` first; asserts LIBERO's check passed within the suite's horizon."""
    original = getattr(cls, method)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cls, method, lambda self, *a: record(self, *a) or original(self, *a))
        episode = run_episode(scene, np.random.default_rng([seed, task, k]), max_steps=HORIZONS[suite],
                              cfg=DEMO_DEFAULTS)
    assert episode["success"], f"start {k}: ended in {episode['stage_names'][int(episode['phase'][-1])]}"
    return episode


def test_the_top_drawer_is_opened_and_the_bowl_put_inside_within_the_suites_horizon():
    """LIBERO-Goal task 3 (move the bowl from under the drawer, open it, put the bowl in) by LIBERO's own check
    within LIBERO-Goal's 300 steps, carried into the drawer just over its walls, not 20 cm over its floor."""
    from corde_rl.tasks.libero.articulation import drawer_top
    from corde_rl.tasks.libero.demonstrator import start_seed

    spec = suite_tasks("libero_goal")[3]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_goal"], joint_slots=JOINT_SLOTS["libero_goal"])
    carried = []
    original = PickPlace.carry_z
    for k in (1, 3):
        scene.reset_sampled(start_seed(0, 3, k))
        top = drawer_top(scene, "wooden_cabinet_1_top_region")
        floor = scene.entity_pose("wooden_cabinet_1_top_region")[0][2]
        recorded_episode(scene, "libero_goal", 3, 0, k, PickPlace, "carry_z",
                         lambda self, *a: carried.append(original(self, *a)))
        assert top + 0.03 < carried[-1] < floor + 0.2
    scene.close()


def test_the_bowl_is_put_in_the_bottom_drawer_and_the_drawer_pushed_shut():
    """LIBERO-10 task 3 by LIBERO's own check within its horizon, from two starts that failed before: one where
    the rim grasp on the bowl's far side carried the hand under the cabinet (the arm stretched, stalled), one where
    the bowl, placed at the region's centre, jammed under the middle drawer. The bowl is held by its side toward
    the drawer's front (a retry's grasp too), and the push ends with the drawer in LIBERO's closed range."""
    from corde_rl.tasks.libero.articulation import drawer_out
    from corde_rl.tasks.libero.demonstrator import start_seed

    spec = suite_tasks("libero_10")[3]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_10"], joint_slots=JOINT_SLOTS["libero_10"])
    region = "white_cabinet_1_bottom_region"
    grasps = []
    for seed, k in ((0, 2), (2, 4)):
        scene.reset_sampled(start_seed(seed, 3, k))
        front = drawer_out(scene, region)
        grasps.clear()
        recorded_episode(scene, "libero_10", 3, seed, k, PickPlace, "act", lambda self, eef: grasps.append(self.grasp))
        assert grasps[0].rim and grasps[0].offset @ front[:2] > 0.02
        assert all(g.rim and g.offset @ front[:2] >= 0 for g in grasps)  # a retry's too (a blocked spot left out)
        assert scene.goal_status() == [True, True]
    scene.close()


@pytest.mark.parametrize("task, primitive", [(7, "turnon"), (0, "open")])
def test_scripted_articulation_succeeds(task, primitive):
    """LIBERO-Goal's knob (turn the stove on) and drawer (open the middle drawer): a scripted episode each, by
    LIBERO's own check, the joint moved into the range its predicate accepts."""
    spec = suite_tasks("libero_goal")[task]
    assert spec.goal[0][0] == primitive
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_goal"], joint_slots=JOINT_SLOTS["libero_goal"])
    scene.reset_sampled(4000 + task)
    before = scene.joint_value(spec.goal[0][1])
    episode = run_episode(scene, np.random.default_rng(task), max_steps=300, cfg=DEMO_DEFAULTS)
    assert episode["success"] and abs(scene.joint_value(spec.goal[0][1]) - before) > 0.1
    assert episode["stage_names"][int(episode["phase"][-1])].startswith(primitive)
    scene.close()


def test_a_goal_without_a_primitive_is_named():
    """A goal predicate no primitive scripts raises ``NoDemonstrator`` naming it; so does a handle that does not
    face out of the cavity it should go into (the hand would have to reach in past the object)."""
    from corde_rl.tasks.base import NoDemonstrator
    from corde_rl.tasks.libero.demonstrator import primitives
    from corde_rl.tasks.libero.inserting import HandleInsert, inward

    with pytest.raises(NoDemonstrator, match="stack"):
        primitives([("stack", "a_1", "b_1")])
    spec = suite_tasks("libero_10")[9]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_10"], joint_slots=JOINT_SLOTS["libero_10"])
    scene.reset_sampled(0)
    style = Style.draw(np.random.default_rng(0), DEMO_DEFAULTS)
    with pytest.MonkeyPatch.context() as patch:  # the mug as if turned about: its handle toward the cavity
        patch.setattr("corde_rl.tasks.libero.inserting.inward", lambda *a: -inward(*a))
        with pytest.raises(NoDemonstrator, match="handle does not face out"):
            HandleInsert(scene, "white_yellow_mug_1", region="microwave_1_heating_region", style=style,
                         down=scene.robot_state()[3:7])
    scene.close()


def test_the_mug_goes_into_the_microwave_by_its_handle_and_the_door_is_shut():
    """LIBERO-10 task 9 by LIBERO's own check within its horizon from two starts: the mug, taken by its handle with
    the fingers pointing into the cavity, ends inside the heating region, and the hand never enters the cavity
    above the mug (the fingertips stay short of the region's centre)."""
    from corde_rl.tasks.libero.demonstrator import start_seed
    from corde_rl.tasks.libero.inserting import HandleInsert

    spec = suite_tasks("libero_10")[9]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_10"], joint_slots=JOINT_SLOTS["libero_10"])
    deepest = []
    for k in (0, 1):
        scene.reset_sampled(start_seed(0, 9, k))
        region = scene.entity_pose("microwave_1_heating_region")[0]
        recorded_episode(scene, "libero_10", 9, 0, k, HandleInsert, "act",
                         lambda self, eef: deepest.append((eef - region) @ self.way_in))
        assert scene.goal_status() == [True, True] and max(deepest) < -0.05
    scene.close()


def test_an_object_the_open_drawer_would_cover_is_moved_aside_first():
    """LIBERO-Goal "open the top drawer and put the bowl inside": where the opened drawer would hang over the bowl
    (a hand coming down would hit it), the plan first moves the bowl to a free spot on the table, a hand's breadth
    clear of the opened drawer, touching nothing else, no farther from the arm's start and not near its base; the
    simulator is left as it was."""
    from corde_rl.tasks.libero.clearing import (BASE_CLEAR, HAND_CLEAR, free_spot, opened_points, overhung,
                                                table_bounds)
    from corde_rl.tasks.libero.demonstrator import primitives, start_seed, with_openings

    spec = suite_tasks("libero_goal")[3]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_goal"], joint_slots=JOINT_SLOTS["libero_goal"])
    scene.reset_sampled(start_seed(0, 3, 2))
    region, bowl = "wooden_cabinet_1_top_region", "akita_black_bowl_1"
    state, shut = scene.flat_state(), scene.entity_points("wooden_cabinet_1")
    drawer = opened_points(scene, region)
    assert np.array_equal(scene.flat_state(), state)
    assert not overhung(scene, bowl, shut) and overhung(scene, bowl, drawer)
    home = scene.robot_state()[:3]
    spot = free_spot(scene, bowl, avoid=drawer, home=home, rng=np.random.default_rng(0))
    centre = scene.entity_pose(bowl)[0]
    hull = scene.entity_points(bowl)
    radius = np.linalg.norm(hull[:, :2] - centre[:2], axis=1).max()
    others, above = scene.obstacle_points(bowl), drawer[drawer[:, 2] > hull[:, 2].min() + 0.005]
    others = others[others[:, 2] > hull[:, 2].min() + 0.005]
    assert np.linalg.norm(above[:, :2] - spot[:2], axis=1).min() > radius + HAND_CLEAR
    assert np.linalg.norm(others[:, :2] - spot[:2], axis=1).min() > radius
    base = scene.data.xpos[scene.model.body("robot0_base").id][:2]
    assert np.linalg.norm(spot[:2] - base) >= BASE_CLEAR
    lower, upper = table_bounds(scene)
    assert np.all(spot[:2] >= lower) and np.all(spot[:2] <= upper) and np.isclose(spot[2], hull[:, 2].min())
    assert np.linalg.norm(spot[:2] - home[:2]) <= max(np.linalg.norm(centre[:2] - home[:2]), 0.25)
    plan = with_openings(scene, primitives(spec.goal), home=home, rng=np.random.default_rng(0))
    assert [k for k, _ in plan] == ["sweep", "open", "pick_place"]  # near enough to slide it there
    assert plan[0][1][0] == bowl and not isinstance(plan[0][1][1], str) and plan[2][1] == (bowl, region)
    scene.close()


def drive(scene, primitive, *, max_steps: int) -> None:
    """Steps ``scene`` with ``primitive`` alone until it is done or ``max_steps`` have passed."""
    for _ in range(max_steps):
        if primitive.done():
            return
        state = scene.robot_state()
        action = np.zeros(7)
        action[3:6] = hold_orientation(state[3:7], primitive.orientation(state[3:7]))
        action[:3], action[6] = primitive.act(state[:3])
        scene.step(action)


def test_a_sweep_slides_the_object_to_its_spot_upright_and_refuses_what_it_cannot():
    """The closed fingers push LIBERO-Goal's bowl along the table to the spot aside (within 3 cm, upright, clear of
    where the drawer will open); a spot beyond ``SWEEP_MAX`` is refused, naming the object."""
    import robosuite.utils.transform_utils as T

    from corde_rl.tasks.libero.clearing import HAND_CLEAR, free_spot, opened_points
    from corde_rl.tasks.libero.demonstrator import start_seed
    from corde_rl.tasks.libero.sweeping import SWEEP_MAX, Sweep, sweep_start

    spec = suite_tasks("libero_goal")[3]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_goal"], joint_slots=JOINT_SLOTS["libero_goal"])
    scene.reset_sampled(start_seed(0, 3, 2))
    region, bowl = "wooden_cabinet_1_top_region", "akita_black_bowl_1"
    drawer = opened_points(scene, region)
    home = scene.robot_state()[:3]
    spot = free_spot(scene, bowl, avoid=drawer, home=home, rng=np.random.default_rng(0))
    rng = np.random.default_rng(1)
    sweep = Sweep(scene, bowl, spot=spot, style=Style.draw(rng, DEMO_DEFAULTS), down=scene.robot_state()[3:7].copy())
    drive(scene, sweep, max_steps=120)
    centre, quat = scene.entity_pose(bowl)
    assert sweep.done() and np.linalg.norm(centre[:2] - spot[:2]) < 0.03
    assert T.quat2mat(quat)[2, 2] > np.cos(np.radians(10))  # upright
    radius = np.linalg.norm(scene.entity_points(bowl)[:, :2] - centre[:2], axis=1).max()
    above = drawer[drawer[:, 2] > centre[2]]
    assert np.linalg.norm(above[:, :2] - centre[:2], axis=1).min() > radius + HAND_CLEAR - 0.02
    far = np.r_[centre[:2] + np.array([SWEEP_MAX + 0.05, 0.0]), centre[2]]
    assert sweep_start(scene, bowl, far) is None
    with pytest.raises(ValueError, match=bowl):
        Sweep(scene, bowl, spot=far, style=Style.draw(rng, DEMO_DEFAULTS), down=scene.robot_state()[3:7].copy())
    scene.close()


def test_a_knob_is_turned_first_and_objects_sharing_a_region_are_placed_side_by_side():
    """LIBERO-10 "put both moka pots on the stove" (and turn it on): the knob first, before the pots stand by it;
    the two pots get places along the burner's longer side, symmetric about its centre, their narrowest widths
    and a gap apart (or 1.8 times the region's half-size where that is less), inside the region LIBERO's check
    accepts. In a basket (LIBERO-10 task 1) they are closer: the open fingers stay inside its walls."""
    from corde_rl.tasks.libero.demonstrator import FINGER_REACH, SHARED_GAP, primitives, spread_on_shared
    from corde_rl.tasks.libero.grasping import narrowest_width

    spec = suite_tasks("libero_10")[8]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_10"], joint_slots=JOINT_SLOTS["libero_10"])
    scene.reset_sampled(0)
    plan = spread_on_shared(scene, primitives(spec.goal))
    assert [k for k, _ in plan] == ["turnon", "pick_place", "pick_place"]
    (_, first), (_, second) = plan[1:]
    assert first[1] == second[1] and {first[0], second[0]} == {"moka_pot_1", "moka_pot_2"}
    size = np.abs(scene.inner.object_sites_dict[first[1]].size[:2])
    widths = [narrowest_width(scene.entity_points(name)) for name in ("moka_pot_1", "moka_pot_2")]
    assert 0.07 < min(widths) and max(widths) < 0.08  # the 7.6 cm bodies, not the handles
    assert np.isclose(np.linalg.norm(first[2] - second[2]), min(np.mean(widths) + SHARED_GAP, 1.8 * size.max()))
    assert np.allclose(first[2], -second[2])
    frame = np.array(scene.inner.sim.data.get_site_xmat(first[1])).reshape(3, 3)
    assert np.all(np.abs(frame.T @ first[2])[:2] < size)
    scene.close()
    basket = Scene(suite_tasks("libero_10")[1], entity_slots=ENTITY_SLOTS["libero_10"],
                   joint_slots=JOINT_SLOTS["libero_10"])  # in a container, the open fingers stay inside its walls
    basket.reset_sampled(0)
    (_, first), (_, second) = spread_on_shared(basket, primitives(basket.spec.goal))
    half = np.abs(basket.inner.object_sites_dict[first[1]].size[:2]).max()
    assert np.allclose(first[2], -second[2]) and np.linalg.norm(first[2]) + FINGER_REACH <= half + 1e-9
    basket.close()


def test_a_start_does_not_depend_on_the_episode_before_it(scene):
    """The same sampled start, once after a fresh reset and once after an episode that closed the hand, gives the
    same state and the same next steps (to 1e-9: with the gripper's command reset first, only rounding-level
    differences remain)."""
    def start_and_steps():
        scene.reset_sampled(7)
        states = [scene.flat_state().copy()]
        for _ in range(5):
            scene.step(np.r_[np.zeros(6), -1.0])
            states.append(scene.flat_state().copy())
        return np.stack(states)

    fresh = start_and_steps()
    for _ in range(10):
        scene.step(np.r_[np.zeros(6), 1.0])  # the hand closes
    np.testing.assert_allclose(start_and_steps(), fresh, rtol=0, atol=1e-9)


def test_a_fixed_start_does_not_depend_on_what_the_simulator_ran_before(scene):
    """LIBERO's fixed initial state k, once after a fresh reset and once after an episode that closed the hand,
    gives bit for bit the same next steps and contact-solver warm start: an evaluation row's episode does not
    depend on which rows its scene ran before (nor, so, on how the rows are split among workers)."""
    init = scene.spec.init_states()[3]

    def start_and_steps():
        scene.reset_to(init, seed=5)
        states = [scene.flat_state().copy()]
        for _ in range(8):
            scene.step(np.r_[0.3, 0.0, -0.5, np.zeros(3), -1.0])
            states.append(scene.flat_state().copy())
        return np.stack(states), scene.data.qacc_warmstart.copy()

    fresh, fresh_warm = start_and_steps()
    for _ in range(10):
        scene.step(np.r_[np.zeros(6), 1.0])  # the hand closes
    again, again_warm = start_and_steps()
    np.testing.assert_array_equal(again, fresh)
    np.testing.assert_array_equal(again_warm, fresh_warm)


def test_a_hinged_door_is_pushed_shut_along_its_arc():
    """LIBERO-10's microwave starts open; the closing push leaves its joint where LIBERO's own predicate calls it
    closed, from two sampled starts (the door alone: the mug's placement has no primitive)."""
    from corde_rl.tasks.libero.hinged import HingedDoor

    spec = suite_tasks("libero_10")[9]
    scene = Scene(spec, entity_slots=ENTITY_SLOTS["libero_10"], joint_slots=JOINT_SLOTS["libero_10"])
    microwave = scene.inner.get_object("microwave_1")
    for attempt in (0, 1):
        scene.reset_sampled(start_seed(0, 9, attempt))
        style = Style.draw(np.random.default_rng(attempt), DEMO_DEFAULTS)
        door = HingedDoor(scene, "microwave_1", style=style, down=scene.robot_state()[3:7].copy())
        assert microwave.is_open(door.value()) and not microwave.is_close(door.value())
        drive(scene, door, max_steps=200)
        assert door.done() and microwave.is_close(door.value())
    with pytest.raises(ValueError, match="closing only"):
        HingedDoor(scene, "microwave_1", style=style, down=scene.robot_state()[3:7], predicate="open")
    scene.close()
