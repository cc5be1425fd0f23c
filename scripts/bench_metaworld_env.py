"""Steps per second of MT10 envs: corde_rl's batched MetaWorldEnv against TorchRL's SerialEnv of GymWrappers.

    OMP_NUM_THREADS=1 python scripts/bench_metaworld_env.py [--envs 10] [--steps 200]

Both step the same 10 tasks (one env each by default) with the same random actions, in one process.
"""
import argparse
import time
import warnings

import torch
from torchrl.envs import GymWrapper, SerialEnv

from corde_rl.tasks.metaworld import MT10_NAMES
from corde_rl.tasks.metaworld.env import MetaWorldEnv, make_sawyer


def rate(env, steps: int, n: int) -> float:
    td = env.reset()
    start = time.perf_counter()
    for _ in range(steps):
        td = env.step(td.set("action", torch.rand(n, 4) * 2 - 1))["next"]
    return steps * n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--envs", type=int, default=10)
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    ours = rate(MetaWorldEnv(env_names=list(MT10_NAMES), num_envs=args.envs, seed=0), args.steps, args.envs)
    names = [MT10_NAMES[i % len(MT10_NAMES)] for i in range(args.envs)]
    serial = SerialEnv(args.envs, [lambda name=name: GymWrapper(make_sawyer(name, 0)) for name in names])
    theirs = rate(serial, args.steps, args.envs)
    print(f"{args.envs} envs x {args.steps} steps: MetaWorldEnv {ours:.0f} steps/s, SerialEnv(GymWrapper) "
          f"{theirs:.0f} steps/s, ratio {ours / theirs:.2f}")


if __name__ == "__main__":
    main()
