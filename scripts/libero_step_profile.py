"""Where a LIBERO env step's time goes (one process, random actions, one row per task): the env's own work
(swapping rows, features, the success check), robosuite's step and, inside it, MuJoCo's C calls.

    OMP_NUM_THREADS=1 python scripts/libero_step_profile.py libero_object --steps 40

Prints one JSON line: row-steps/s, and each part's share of the profiled time (cProfile's cumulative times;
profiling itself slows the Python parts, so the shares lean toward them).
"""
import argparse
import cProfile
import json
import pstats
import time

import torch

from corde_rl.tasks import get_task


def cumulative(stats: pstats.Stats, match) -> float:
    """The summed cumulative time of the profiled functions ``match`` accepts (file, line, name)."""
    return sum(row[3] for key, row in stats.stats.items() if match(*key))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("suite")
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    task = get_task(args.suite, max_steps=10 * args.steps)
    rows = 10  # every LIBERO suite has ten tasks: row i runs task i
    env = task.make_env(rows, seed=args.seed)
    td = env.reset()
    g = torch.Generator().manual_seed(args.seed)
    profile, start = cProfile.Profile(), time.perf_counter()
    profile.enable()
    for _ in range(args.steps):
        td["action"] = torch.rand(rows, 7, generator=g) * 2 - 1
        td = env.step(td)["next"]
    profile.disable()
    wall = time.perf_counter() - start
    env.close()
    stats = pstats.Stats(profile)
    total = cumulative(stats, lambda f, line, name: name == "_step" and f.endswith("libero/env.py"))
    robosuite = cumulative(stats, lambda f, line, name: name == "step" and f.endswith("robosuite/environments/base.py"))
    mujoco = cumulative(stats, lambda f, line, name: name in ("<built-in method mujoco._functions.mj_forward>",
                                                              "<built-in method mujoco._functions.mj_step>"))
    print(json.dumps({"suite": args.suite, "rows": rows, "steps": args.steps,
                      "row_steps_per_s": round(rows * args.steps / wall, 1),
                      "share_robosuite_step": round(robosuite / total, 3),
                      "share_mujoco_c_calls": round(mujoco / total, 3),
                      "share_env_wrapper": round((total - robosuite) / total, 3),
                      "threads": torch.get_num_threads()}))


if __name__ == "__main__":
    main()
