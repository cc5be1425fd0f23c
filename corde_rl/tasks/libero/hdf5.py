"""LIBERO's demonstration files both ways: one HDF5 file per task (``<task name>_demo.hdf5``), group ``data``
(attributes ``problem_info`` with the task's instruction, ``bddl_file_name``, ``env_args``, ``total``,
``num_demos``), one ``data/demo_<i>`` per episode with ``actions`` [T, 7], ``states`` [T, S] (MuJoCo's
flattened state before each step), ``robot_states``, ``rewards``, ``dones`` and ``obs/<key>`` (the arm's
``ee_pos``, ``ee_ori``, ``ee_states``, ``gripper_states``, ``joint_states``).

Reading keeps only ``actions`` and ``states``: each step's observation is rebuilt by setting its recorded
state in the task's own scene, so LIBERO's human datasets (whose observations are images and the arm) train
a state-based policy through ``data.hdf5=FILE_OR_FOLDER``. The task is found from the file's instruction.
Rebuilt observations differ from those an episode records live by up to about 3e-3 (robosuite's step leaves
body positions as computed before its last physics substep's integration; a set state is fully forwarded).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from corde_rl.data.dataset import episode_bounds
from corde_rl.data.hdf5 import DEMO, _h5py
from corde_rl.tasks.libero.suites import ENTITY_SLOTS, JOINT_SLOTS, N_TASKS, NEIGHBOUR_SLOTS, TaskSpec, suite_tasks


def _words(text) -> str:
    text = "".join(text) if isinstance(text, (list, tuple)) else str(text)
    return " ".join(re.sub(r"[^a-z0-9]+", " ", text.lower()).split())


def demo_file_name(spec: TaskSpec) -> str:
    return f"{spec.name}_demo.hdf5"


def task_of_file(path: Path, suite: str) -> TaskSpec:
    """The task of ``suite`` a LIBERO file holds (by its instruction, else its BDDL or file name)."""
    h5py = _h5py()
    with h5py.File(path, "r") as f:
        attrs = dict(f["data"].attrs) if "data" in f else {}
    specs = suite_tasks(suite)
    if "problem_info" in attrs:
        language = _words(json.loads(attrs["problem_info"]).get("language_instruction", ""))
        found = [s for s in specs if _words(s.language) == language]
        if found:
            return found[0]
    names = [Path(str(attrs.get("bddl_file_name", ""))).stem, path.stem.removesuffix("_demo")]
    found = [s for s in specs if s.name in names]
    if not found:
        raise ValueError(f"{path}: holds none of {suite}'s tasks (instruction "
                         f"{attrs.get('problem_info', 'missing')!r}, file name {path.name}); {suite} has "
                         f"{[s.name for s in specs]}")
    return found[0]


def write_libero_hdf5(dataset, folder: str | Path, suite: str) -> list[Path]:
    """Writes a LIBERO step dataset (with ``sim_state``) as LIBERO's files, one per task in ``folder``."""
    from corde_rl.tasks.libero.scene import Scene

    if "sim_state" not in dataset.keys():
        raise ValueError("exporting to LIBERO's layout needs the demonstrations' simulator states (sim_state); "
                         "these demos have none (made by an older corde_rl, or read from a file without them)")
    h5py, folder = _h5py(), Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    starts, ends = episode_bounds(dataset["episode"].numpy())
    tasks = dataset["meta", "task"].numpy()[starts]
    states, actions = dataset["sim_state"].numpy(), dataset["action"].numpy()
    written = []
    for spec in suite_tasks(suite):
        episodes = [(s, e) for s, e, t in zip(starts, ends, tasks) if t == spec.index]
        if not episodes:
            continue
        scene = Scene(spec, entity_slots=ENTITY_SLOTS[suite], joint_slots=JOINT_SLOTS[suite],
                      neighbour_slots=NEIGHBOUR_SLOTS[suite])
        path = folder / demo_file_name(spec)
        with h5py.File(path, "w") as f:
            data = f.create_group("data")
            data.attrs["problem_info"] = json.dumps({"problem_name": spec.name, "domain_name": "robosuite",
                                                     "language_instruction": spec.language})
            data.attrs["bddl_file_name"] = spec.bddl
            data.attrs["env_args"] = json.dumps({"type": 1, "env_name": spec.name, "suite": suite,
                                                 "controller": "OSC_POSE", "source": "corde_rl scripted"})
            data.attrs["num_demos"], data.attrs["total"] = len(episodes), int(sum(e - s for s, e in episodes))
            for i, (s, e) in enumerate(episodes):
                recorded = states[s:e][:, ~np.isnan(states[s:e]).all(0)]
                demo = data.create_group(f"demo_{i}")
                demo.attrs["num_samples"], demo.attrs["init_state"] = e - s, recorded[0]
                demo.create_dataset("actions", data=actions[s:e].astype(np.float64))
                demo.create_dataset("states", data=recorded)
                for key, value in _arm_record(scene, recorded).items():
                    demo.create_dataset(key, data=value)
                rewards = np.zeros(e - s)
                rewards[-1] = 1.0  # the last step reached the goal (the demos kept are successes)
                demo.create_dataset("rewards", data=rewards)
                demo.create_dataset("dones", data=rewards.astype(np.uint8))
        scene.close()
        written.append(path)
    return written


def _arm_record(scene, states: np.ndarray) -> dict[str, np.ndarray]:
    """LIBERO's arm datasets (``obs/*`` and ``robot_states``) of an episode's recorded states."""
    obs, robot = {}, []
    for state in states:
        scene.set_flat_state(state)
        for key, value in scene.proprio().items():
            obs.setdefault(f"obs/{key}", []).append(value)
        arm = scene.robot_state()  # position, quaternion, fingers
        robot.append(np.concatenate([arm[7:9], arm[:3], arm[3:7]]))
    out = {k: np.array(v) for k, v in obs.items()}
    out["obs/ee_states"] = np.concatenate([out["obs/ee_pos"], out["obs/ee_ori"]], 1)
    return out | {"robot_states": np.array(robot)}


def libero_files(source: str | Path) -> list[Path]:
    """``source``'s LIBERO files: the file itself, or a folder's ``*.hdf5`` in name order."""
    source = Path(source)
    files = sorted(source.glob("*.hdf5")) if source.is_dir() else [source]
    if not files or not all(f.is_file() for f in files):
        raise FileNotFoundError(f"no LIBERO HDF5 file at {source}" + (" (the folder holds no *.hdf5)"
                                                                      if source.is_dir() else ""))
    return files


def read_libero_hdf5(source: str | Path, suite: str) -> list[dict]:
    """LIBERO files (one, or a folder of them) of ``suite`` -> demonstrations (observation rebuilt from each
    step's recorded state, the task's one-hot appended; actions as recorded; task id from the file)."""
    from corde_rl.tasks.libero.scene import Scene

    h5py, demos = _h5py(), []
    for path in libero_files(source):
        spec = task_of_file(path, suite)
        one_hot = np.eye(N_TASKS, dtype=np.float32)[spec.index]
        scene = Scene(spec, entity_slots=ENTITY_SLOTS[suite], joint_slots=JOINT_SLOTS[suite],
                      neighbour_slots=NEIGHBOUR_SLOTS[suite])
        with h5py.File(path, "r") as f:
            names = sorted((n for n in f["data"] if DEMO.match(n)), key=lambda n: int(DEMO.match(n).group(1)))
            if not names:
                raise ValueError(f"{path}: 'data' holds no demo_<i> groups")
            for name in names:
                demo = f["data"][name]
                missing = [k for k in ("actions", "states") if k not in demo]
                if missing:
                    raise ValueError(f"{path}: data/{name} lacks {missing} (LIBERO's layout: actions, states, obs/*)")
                actions, states = np.asarray(demo["actions"], dtype=np.float32), np.asarray(demo["states"])
                if actions.ndim != 2 or actions.shape[1] != 7 or len(states) != len(actions):
                    raise ValueError(f"{path}: data/{name} has actions {list(actions.shape)} and states "
                                     f"{list(states.shape)}: expected [T, 7] and [T, S]")
                features = []
                for state in states:
                    try:
                        scene.set_flat_state(state)
                    except ValueError as err:
                        raise ValueError(f"{path}: data/{name}: {err}") from None
                    features.append(scene.features())
                obs = np.concatenate([np.array(features), np.repeat(one_hot[None], len(actions), 0)], 1)
                demos.append({"observation": obs.astype(np.float32), "action": actions, "sim_state": states,
                              "task": spec.index})
        scene.close()
    return demos
