"""A policy on LIBERO's fixed starts as they are, or with each start first settled the way a demonstration's was
before 03b2ee8 (``Scene.settle`` alone: the arm held, the hand opening, until no object moves; since then a
demonstration's start also puts the robot back at rest, ``Scene.rest_robot``): does that gap between demonstration
and evaluation starts (scripts/libero_start_gap.py) cost success?

    python scripts/libero_settled_starts.py task=libero_object policy=corde eval.n_episodes=100 settled=false
    python scripts/libero_settled_starts.py task=libero_object policy=corde eval.n_episodes=100 settled=true

A diagnostic, not an evaluation protocol: the settled starts are not LIBERO's. Runs in one process (the patched
reset lives in this process only), on the cached artefacts of ``distill_corde.py`` for the task.
"""
import os
import sys
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from corde_rl.builders import Builder
from corde_rl.tasks.libero.scene import Scene

CONFIG_DIR = Path(__file__).resolve().parents[1] / "recipes" / "config"
POLICIES = ("corde", "teacher")


def settle_after_reset(reset_to):
    def settled(self, init_state, seed: int = 0):
        reset_to(self, init_state, seed)
        self.settle()
    return settled


def main(argv: list[str]) -> None:
    own = dict(a.split("=", 1) for a in argv if a.split("=", 1)[0] in ("policy", "settled"))
    overrides = [a for a in argv if a.split("=", 1)[0] not in own] + ["eval.workers=1"]
    policy_name, settled = own.get("policy", "corde"), own.get("settled", "false").lower()
    if policy_name not in POLICIES or settled not in ("true", "false"):
        raise SystemExit(f"policy must be one of {POLICIES} and settled true or false; got {own}")
    with initialize_config_dir(str(CONFIG_DIR), version_base=None):
        cfg = compose("distill_corde", overrides=overrides)
    if not str(cfg.task.name).startswith("libero"):
        raise SystemExit(f"task={cfg.task.name} is not a LIBERO suite")
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    b = Builder(cfg)
    b.demos()
    teacher = b.teacher()
    if policy_name == "corde":
        policy, sampling = b.corde(teacher, b.concept_encoder()), b.eval_sampling(b.corde_sampling())
    else:
        policy, sampling = teacher, b.eval_sampling()
    if settled == "true":
        Scene.reset_to = settle_after_reset(Scene.reset_to)
    summary = b.evaluate(policy, sampling)[0]
    print(f"{cfg.task.name} {policy_name}, starts {'settled' if settled == 'true' else 'as LIBERO gives them'}: "
          f"success {summary['success_rate']:.3f} on {summary['n_episodes']} episodes "
          f"(seed {list(cfg.eval.seeds)}), mean episode length {summary['mean_episode_length']:.1f}")
    for name, rate in summary.get("success_rate_per_task", {}).items():
        print(f"  {name:60s}{rate:.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
