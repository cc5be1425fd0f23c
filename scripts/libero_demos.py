"""The LIBERO demonstrator's success per task by LIBERO's own check, before any filtering: episodes from starts the
task's placement sampler draws (as demonstrations do), each with its own manner.

    python scripts/libero_demos.py libero_object --episodes 4
    python scripts/libero_demos.py libero_goal --tasks 3 --episodes 4 --horizon 600 --stages

``--stages`` prints each episode's steps per stage (where the time goes); ``--horizon`` overrides the suite's.
Its episodes draw their manners from ``[seed, task, episode]``, not as a build does. ``--as-build N`` instead replays
what ``python recipes/make_demos.py task=SUITE`` (data.seed = ``--seed``) does for each task until N are kept, by the
build's own function, and prints its success before filtering (the figure its ``stats.json`` records):

    python scripts/libero_demos.py libero_spatial --tasks 9 --as-build 50
"""
import argparse
import time

import numpy as np

from corde_rl.tasks.base import NoDemonstrator
from corde_rl.tasks.libero import ENTITY_SLOTS, JOINT_SLOTS
from corde_rl.tasks.libero.demonstrator import DEMO_DEFAULTS, demonstrations, run_episode, start_seed
from corde_rl.tasks.libero.scene import Scene
from corde_rl.tasks.libero.suites import HORIZONS, NEIGHBOUR_SLOTS, suite_tasks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("suite", choices=sorted(HORIZONS))
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--tasks", type=int, nargs="*", help="task indices (default: all ten)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--horizon", type=int, help="steps per episode (default: the suite's horizon)")
    parser.add_argument("--stages", action="store_true", help="print each episode's steps per stage")
    parser.add_argument("--as-build", type=int, metavar="N", help="replay a demonstrations build's tries until N kept")
    args = parser.parse_args()
    n_tasks = len(suite_tasks(args.suite))
    if args.tasks and not all(0 <= t < n_tasks for t in args.tasks):
        parser.error(f"--tasks {args.tasks}: {args.suite} has tasks 0 to {n_tasks - 1}")
    if args.as_build is not None and args.as_build < 1:
        parser.error(f"--as-build {args.as_build}: the demonstrations to keep per task must be at least 1")
    horizon = args.horizon or HORIZONS[args.suite]
    if args.as_build:
        return replay_build(args, horizon)
    total, start = [], time.perf_counter()
    for spec in suite_tasks(args.suite):
        if args.tasks and spec.index not in args.tasks:
            continue
        scene = Scene(spec, entity_slots=ENTITY_SLOTS[args.suite], joint_slots=JOINT_SLOTS[args.suite])
        wins, lengths, stuck = 0, [], []
        for k in range(args.episodes):
            scene.reset_sampled(start_seed(args.seed, spec.index, k))
            rng = np.random.default_rng([args.seed, spec.index, k])
            try:
                episode = run_episode(scene, rng, max_steps=horizon, cfg=DEMO_DEFAULTS)
            except NoDemonstrator as err:
                print(f"{args.suite} task {spec.index} {spec.name}: no demonstrator ({err})", flush=True)
                break
            wins += episode["success"]
            lengths.append(episode["steps"])
            if not episode["success"]:
                stuck.append(episode["stage_names"][int(episode["phase"][-1])])
            if args.stages:
                stages, counts = np.unique(episode["phase"], return_counts=True)
                print(f"  episode {k} ({'success' if episode['success'] else 'failure'}, {episode['steps']} steps): "
                      + ", ".join(f"{episode['stage_names'][s]} {c}" for s, c in zip(stages, counts)), flush=True)
        scene.close()
        total.append(wins / args.episodes)
        if not lengths:
            continue
        print(f"{args.suite} task {spec.index} {spec.name}: {wins}/{args.episodes} "
              f"(steps {lengths}; failures ended in {stuck or '-'})", flush=True)
    print(f"{args.suite}: mean success {np.mean(total):.3f} over {len(total)} tasks x {args.episodes} episodes "
          "(a task without a demonstrator counts 0) "
          f"({time.perf_counter() - start:.0f} s)")


def replay_build(args, horizon: int) -> None:
    """Each chosen task as a demonstrations build runs it (its order of starts and manners), alone."""
    start, specs = time.perf_counter(), suite_tasks(args.suite)
    for spec in specs:
        if args.tasks and spec.index not in args.tasks:
            continue
        per_task = [args.as_build if t == spec.index else 0 for t in range(len(specs))]
        _, stats = demonstrations(args.suite, per_task=per_task, seed=args.seed, max_steps=horizon, cfg=DEMO_DEFAULTS,
                                  entity_slots=ENTITY_SLOTS[args.suite], joint_slots=JOINT_SLOTS[args.suite],
                                  neighbour_slots=NEIGHBOUR_SLOTS[args.suite])
        tried = stats["demo_episodes_tried"][spec.name]
        print(f"{args.suite} task {spec.index} {spec.name}: success before filtering "
              f"{stats['demo_success_before_filter'][spec.name]:.3f} ({args.as_build} kept of {tried} tried)", flush=True)
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
