"""robosuite's step without the observables nothing reads, bit-identical in what it simulates.

Each of a control step's 25 simulator substeps updates every observable of the env (most of them objects' poses
relative to the hand), and a ``Scene`` reads 4 robot keys. ``trim_observables``
drops the rest. A test runs the demonstrator with and without it and compares every state and action exactly.
(The controller's own ``sim.forward()`` after the step loop's is not redundant, though it looks so: it moves the
constraint solver's warm start; dropping it changed the states within an episode, so it stays.)
"""
from __future__ import annotations

READ_OBSERVABLES = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "robot0_joint_pos")


def trim_observables(env) -> None:
    """Drops ``env``'s observables but ``READ_OBSERVABLES`` (robosuite 1.4 builds them anew only at a hard
    reset: callers trim again after one, ``Scene.step`` whenever there are more)."""
    observables = env._observables
    missing = [name for name in READ_OBSERVABLES if name not in observables]
    if missing:
        raise KeyError(f"robosuite env {type(env).__name__} has no observables {missing}")
    for name in [name for name in observables if name not in READ_OBSERVABLES]:
        del observables[name]
