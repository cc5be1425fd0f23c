# @package _global_
# Meta-World MT10: ten manipulation skills on one Sawyer arm; demos from Meta-World's scripted policies.
task:
  name: mt10
  demo: {noise: 0.1, speed: [0.7, 1.0], pause_prob: 0.02, pause_max: 5}
env:                  # every key reaches the env (MetaWorldTask.default_settings)
  env_names: [reach-v3, push-v3, pick-place-v3, door-open-v3, drawer-open-v3, drawer-close-v3,
              button-press-topdown-v3, peg-insert-side-v3, window-open-v3, window-close-v3]
  max_steps: 500      # Meta-World's max_path_length: truncation; success terminates
data:
  n_demos: 500        # 50 per task, the tasks in turn
model:                # the task id enters as the observation's one-hot tail
  kind: transformer   # (named, so that recipes without a model group validate it too)
  d_model: 128
  n_layers: 4
optim:
  steps: 8000         # about 23 min on 2 cores (batch 256)
eval:
  n_episodes: 500     # 50 per task over held-out goal variations
