"""How the first observations of a suite's demonstrations differ from those of LIBERO's fixed evaluation starts:
mean and spread of the arm's features (hand position, orientation, finger joints) over each set.

    python scripts/libero_start_gap.py libero_object cache/demos/9a87418536c9/data --rows 50

The demos folder is a demos artefact's ``data`` (a TensorDict memmap with ``observation`` and ``step``); ``--rows``
evaluation rows are reset (row i: task i mod 10, fixed start i div 10), as an evaluation resets them.
"""
import argparse
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from corde_rl.tasks.registry import get_task

ARM_FEATURES = {"hand position (m)": slice(0, 3), "hand quaternion": slice(3, 7), "finger joints (m)": slice(7, 9)}


def first_observations(data_dir: Path) -> np.ndarray:
    data = TensorDict.load_memmap(data_dir)
    if "step" not in data.keys() or "observation" not in data.keys():
        raise ValueError(f"{data_dir} is not a demos artefact's data folder (it needs 'observation' and 'step')")
    return data["observation"][data["step"].reshape(-1) == 0].numpy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("suite")
    parser.add_argument("demos", type=Path)
    parser.add_argument("--rows", type=int, default=50)
    args = parser.parse_args()
    if not args.demos.is_dir():
        raise SystemExit(f"no demos data folder at {args.demos}")
    if not args.suite.startswith("libero"):
        raise SystemExit(f"'{args.suite}' is not a LIBERO suite")
    task = get_task(args.suite)
    demos = first_observations(args.demos)
    with torch.no_grad():
        starts = task.make_env(num_envs=args.rows, split="eval", seed=0).reset()["observation"].numpy()
    print(f"{args.suite}: {len(demos)} demonstration starts, {len(starts)} evaluation starts")
    for name, cols in ARM_FEATURES.items():
        for label, obs in (("demos", demos), ("eval", starts)):
            print(f"{name:20s}{label:>6s}  mean {np.round(obs[:, cols].mean(0), 4)}  std {np.round(obs[:, cols].std(0), 4)}")


if __name__ == "__main__":
    main()
