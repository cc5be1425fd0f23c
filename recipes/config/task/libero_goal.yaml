# @package _global_
# LIBERO-Goal: one kitchen scene, ten goals (drawers, stove, placing, pushing).
# State only (the arm, each goal entity's pose, the 3 nearest other objects' poses, articulated joints, the one-hot); LIBERO's own success
# check; evaluation from LIBERO's 50 fixed initial states per task; demos scripted from starts its sampler draws.
task:
  name: libero_goal
  demo: {speed: [0.7, 1.0], hover: [0.06, 0.10], offset: 0.006, pause_prob: 0.01, pause_max: 4, yaw_jitter: 0.1}
env:                  # every key reaches the env (LiberoTask.default_settings)
  max_steps: 300       # the community's LIBERO evaluation horizon for this suite: truncation; success terminates
  sampled_starts: false  # true: evaluate from starts the placement sampler draws (the demonstrations' kind)
data:
  n_demos: 500        # 50 per task, as LIBERO's human datasets
model:                # the task id enters as the observation's one-hot tail
  kind: transformer
  d_model: 128
  n_layers: 4
concepts:             # the learnt encoder does not see the task's one-hot: its concepts follow the stages across tasks
  task_blind: true    # (seen, not blind: one expert a task; docs/libero.md, "2026-12-25, late morning")
optim:
  steps: 16000       # at 8000 LIBERO-Object's teacher loss still fell (0.026 to 0.013) as the LR reached 0; see docs/libero.md
eval:
  n_episodes: 500     # 50 per task: each of LIBERO's 50 fixed initial states once
  workers: 2          # simulator-bound: one process per core
  warm_start: null    # every plan from noise: on LIBERO-Object warm replans lost grasps (0.78 against 0.90
                      # fresh, 100 episodes; docs/libero.md)
distill:
  eval:               # CoRDE's scheme on LIBERO: fresh plans too, 4 actions a plan, 2 calls (a refine from 0.2);
    warm_start: null  # null takes eval.warm_start (null above). Warm plans per step lost grasps (0.69 against
    n_action_steps: 4 # 0.78, 100 episodes; docs/libero.md). The task yaml loads after distill/*: this wins there too
    refine_start: 0.2
